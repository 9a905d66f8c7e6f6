"""The temporal estimator: every surface's distance, and the wall's side, from a causal window of
what the robot feels and what its flight stack commands, with a calibrated 90 % interval.

Why a window. A per-sample DNN sees one instant of the motor commands, and near the ground and
near a ceiling both lower the command: it cannot tell them apart, and over a ramp the ceiling
network answers "close" (the aliasing of the temporal-estimator issue). Over a second or two the
two surfaces differ in sign: thrust grows as the vehicle descends toward a ground (a restoring
stiffness) and as it climbs toward a ceiling (a destabilising one), and the flight stack's own
setpoint error, commanded acceleration and velocity say which motion it asked for. The same
signals explain the side-pair changes of a manoeuvre, which otherwise hide a wall's.

Architecture: a small dilated causal 1-D CNN (kernel 5, dilations 1, 2, 4; receptive field 29
samples = 1.45 s at 20 Hz) over a window of ``window_s`` seconds (3 s), then the last time step and the
window mean, then the heads. Chosen over a GRU because a fixed window is the same computation
offline and online (:mod:`ipe_gym.learning.temporal_online` streams the same network one column
per layer and step, with no hidden state beyond the window), and the convolutions train in
parallel over time on two CPU cores. The ``members`` networks of the ensemble are one module with grouped convolutions
(``groups=members``), so one forward and backward pass trains them all, as the paper's DNNs are
trained as one batched ensemble.

Outputs, per member: for each surface (ground, ceiling, wall) a Gaussian mean and log standard
deviation of the distance (heteroscedastic), and a 2-vector whose direction is the wall's side in
the heading frame (forward, left). A distance at the env's cap ``d_cap`` (nothing within d_max)
is a *censored* target: its likelihood is P(d >= d_cap) = Phi((mu - d_cap) / sigma) (a Tobit
model), never a made-up distance. The wall-direction loss (1 - cos) counts only where a wall lies
within the cap.

Uncertainty: the members' mixture (mean of the means; variance = mean of the variances plus the
variance of the means), then one temperature per surface, fitted on validation trials so that the
central ``interval`` (90 %) interval covers that fraction; coverage is then measured on test trials.
A censored target counts as covered when the interval's upper end reaches d_cap.

Lag: an estimate from a window of the past trails a distance that changes. On the same validation
trials, :func:`ipe_gym.learning.temporal_calibration.fit_lag` finds per surface the delay of the
true distance that the median matches best. The avoidance field's surface memory
(:mod:`ipe_gym.avoidance.memory`) takes the vehicle's own motion over that delay off each estimate.
The temperature and the lag are fitted by :mod:`ipe_gym.learning.temporal_calibration`.
Checkpoints are ``torch.save`` of tensors and plain values, loaded with ``weights_only=True``.
"""

from __future__ import annotations

import math
import pickle
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import Field
from scipy import stats
from torch import nn
from tqdm import tqdm

from ipe_gym.atomic import atomic_path
from ipe_gym.components import ComponentConfig, Positive, validate_config
from ipe_gym.learning.temporal_calibration import CENSOR_TOLERANCE, fit_lag, fit_temperature
from ipe_gym.learning.temporal_estimate import TemporalEstimate as TemporalEstimate  # re-exported: it lived here before
from ipe_gym.learning.temporal_estimate import mix_members
from ipe_gym.learning.temporal_inputs import (
    SIDE_SHIFT_COLUMNS,
    STIFFNESS_COLUMNS,
    RunningStiffness,
    WindowedData,
    input_features,
    reference_rows,
    relative_columns,
    side_shift_columns,
    stiffness_columns,
)
from ipe_gym.runs import first_line

DILATIONS = (1, 2, 4)


class TemporalSettings(ComponentConfig):
    """How the temporal estimator is built and trained (``ipe-gym models --temporal-*``)."""

    window_s: Positive = 3.0  # s of history per estimate (1.5 periods of the 0.5 Hz dither)
    members: int = Field(4, ge=1)  # networks in the ensemble
    hidden: int = Field(32, ge=4)  # convolution channels per member
    kernel: int = Field(5, ge=2)
    epochs: int = Field(16, ge=1)
    batch_size: int = Field(256, ge=8)
    learning_rate: Positive = 2e-3
    weight_decay: float = Field(1e-4, ge=0)
    stride: int = Field(3, ge=1)  # training windows end at every stride-th row (neighbours are near copies)
    interval: float = Field(0.9, gt=0, lt=1)  # central interval the temperature is fitted to
    validation_fraction: float = Field(0.2, gt=0, lt=1)  # of the training trials, for the temperature
    # from each dataset's trials (off: from all at once, as before): seed 1's draw took 4 of the
    # ground sinusoid's 7 (docs/temporal/report.md, "Twelve members")
    validation_by_dataset: bool = False
    # also input each opposite side pair's difference less its value at the flight's start (the
    # reference, reference_s below): the per-flight trim of mismatched motors and an offset payload
    # is as large as a wall's signal at 2 R, and this removes it (temporal_inputs.input_features)
    side_shift: bool = True
    # read motor and motor_pairs less the reference too (the raw level is each flight's payload and
    # battery). Off: eq. (11) rose but the closed loop fell (docs/temporal/report.md, "The steady approach")
    relative_motors: bool = False
    # s: the reference is the mean of each flight's first reference_s seconds (earlier rows: so far);
    # one row's wake noise would bias a whole flight by a fifth of a wall's change at 3-4 R. 0: the
    # first row alone (checkpoints from before this setting)
    reference_s: float = Field(1.0, ge=0)
    # s: also input the vertical stiffness over the last stiffness_s seconds (the slope of the mean
    # command against height, temporal_inputs.stiffness_features), the cue that tells a ceiling from
    # free air and a ground. 0: off, as checkpoints before it load; `ipe-gym models` trains with 3 s
    # (avoidance.policies.TEMPORAL_STIFFNESS_S; docs/temporal/report.md, "A larger dither ...")
    stiffness_s: float = Field(0.0, ge=0)
    seed: int = 0


def window_length(settings: TemporalSettings, control_hz: float) -> int:
    return max(DILATIONS[-1] * (settings.kernel - 1) + 1, int(round(settings.window_s * control_hz)))


def stiffness_span(settings: TemporalSettings, control_hz: float) -> int:
    """Rows each stiffness input is fitted over (at least 3: an intercept, a trend and a slope)."""
    return max(3, int(round(settings.stiffness_s * control_hz)))


class TemporalNet(nn.Module):
    """``members`` dilated causal CNNs side by side (grouped convolutions): (B, C, W) -> mean and
    log sigma (M, B, 3) of ln(d / d_cap), and the wall side (M, B, 2)."""

    def __init__(self, n_inputs: int, settings: TemporalSettings):
        super().__init__()
        m, h, k = settings.members, settings.hidden, settings.kernel
        self.members, self.n_inputs = m, n_inputs
        layers, width = [], n_inputs * m
        for dilation in DILATIONS:
            layers += [nn.Conv1d(width, h * m, k, dilation=dilation, groups=m), nn.GELU()]
            width = h * m
        self.body = nn.Sequential(*layers)
        self.mix = nn.Sequential(nn.Conv1d(2 * h * m, h * m, 1, groups=m), nn.GELU())
        self.head = nn.Conv1d(h * m, 8 * m, 1, groups=m)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        z = self.body(x.repeat(1, self.members, 1))  # (B, M*H, W')
        return self.heads(z[:, :, -1], z.mean(dim=2))

    def heads(self, last: torch.Tensor, mean: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The outputs from the body's last output column and its mean over the window (B, M*H each)."""
        b = last.shape[0]
        m, h = self.members, last.shape[1] // self.members
        features = torch.cat([last.reshape(b, m, h), mean.reshape(b, m, h)], dim=2)
        out = self.head(self.mix(features.reshape(b, 2 * h * m, 1)))[:, :, 0].reshape(b, m, 8).transpose(0, 1)
        return self.split(out)

    @staticmethod
    def split(out: Any) -> tuple[Any, Any, Any]:
        """The heads' 8 outputs per member (M, B, 8) as mean and log sigma of ln(d / d_cap), and side;
        a torch tensor or, from the online estimator's compiled heads, a NumPy array."""
        return out[..., 0:3] - 1.0, out[..., 3:6].clip(-5.0, 2.0), out[..., 6:8]  # starts at d_cap / e


class TemporalEstimator:
    """A trained temporal estimator: its network, input layout, standardisation and temperatures."""

    def __init__(
        self,
        net: TemporalNet,
        settings: TemporalSettings,
        channels: Mapping[str, Sequence[str]],
        input_mean: np.ndarray,
        input_std: np.ndarray,
        d_cap: float,
        control_hz: float,
        temperature: np.ndarray | None = None,
        meta: Mapping[str, Any] | None = None,
        lag: np.ndarray | None = None,
    ):
        self.net, self.settings = net.eval(), settings
        self.channels = {key: tuple(columns) for key, columns in channels.items()}
        self.input_mean, self.input_std = np.asarray(input_mean, np.float32), np.asarray(input_std, np.float32)
        self.d_cap, self.control_hz = float(d_cap), float(control_hz)
        self.window = window_length(settings, control_hz)
        self.temperature = np.ones(3) if temperature is None else np.asarray(temperature, dtype=float)
        self.z = float(stats.norm.ppf(0.5 + settings.interval / 2))
        self.meta = dict(meta or {})
        self.shift = side_shift_columns(self.channels, settings.side_shift)
        self.relative = relative_columns(self.channels, settings.relative_motors)
        self.reference_count = reference_rows(settings.reference_s, control_hz)  # rows each reference averages
        self.stiffness = stiffness_columns(self.channels, settings.stiffness_s > 0)
        self.stiffness_span = stiffness_span(settings, control_hz)
        # (3,) s per surface (fit_lag); None: not fitted (a checkpoint from before the lag fit)
        self.lag = None if lag is None else np.asarray(lag, dtype=float)

    @property
    def columns(self) -> tuple[str, ...]:
        """The raw channel columns a window holds, in order."""
        return tuple(c for columns in self.channels.values() for c in columns)

    @property
    def features(self) -> tuple[str, ...]:
        """Every input of the network in order, the :attr:`columns` (those at ``relative`` less the
        flight's reference), then the side shift's two and the stiffness's two
        (:func:`ipe_gym.learning.temporal_inputs.input_features`)."""
        return (
            self.columns
            + (SIDE_SHIFT_COLUMNS if self.shift is not None else ())
            + (STIFFNESS_COLUMNS if self.stiffness is not None else ())
        )

    def running_stiffness(self, n: int) -> RunningStiffness | None:
        """The loop's form of the stiffness input for n vehicles (None: not read)."""
        if self.stiffness is None:
            return None
        return RunningStiffness(n, self.stiffness, self.stiffness_span, 1.0 / self.control_hz)

    def stiffness_windows(self, data: WindowedData, rows: np.ndarray) -> np.ndarray | None:
        """The stiffness inputs of the windows ending at ``rows`` of recorded flights (None: not read)."""
        if self.stiffness is None:
            return None
        return data.stiffness_windows(rows, self.window, self.stiffness, self.stiffness_span, 1.0 / self.control_hz)

    # ---------------------------------------------------------------- inference
    def predict_rows(self, data: WindowedData, rows: np.ndarray, batch: int = 4096) -> TemporalEstimate:
        """The estimates at ``rows`` of recorded flights, each from its window and its references
        (built ``batch`` rows at a time: a whole test split's windows would take gigabytes)."""
        needs_reference = self.shift is not None or bool(self.relative)
        parts = []
        for start in range(0, len(rows), batch):
            chunk = rows[start : start + batch]
            reference = data.reference_windows(chunk, self.window, self.reference_count) if needs_reference else None
            stiffness = self.stiffness_windows(data, chunk)
            parts.append(self._member_outputs(data.windows(chunk, self.window), reference, batch, stiffness))
        return self.mixture(*(np.concatenate([p[k] for p in parts], axis=1) for k in range(3)))

    def predict(
        self,
        windows: np.ndarray,
        reference: np.ndarray | None = None,
        batch: int = 4096,
        stiffness: np.ndarray | None = None,
    ) -> TemporalEstimate:
        """windows (N, W, C) of raw channel values (oldest first), and with a side shift or relative
        motors the reference of every window column (N, W, C): the mean of its flight's first
        ``reference_count`` rows up to that column; with ``stiffness_s`` the stiffness inputs of every
        window column (N, W, 2) -> :class:`~ipe_gym.learning.temporal_estimate.TemporalEstimate`.
        :meth:`predict_rows` builds them all from recorded flights."""
        return self.mixture(*self._member_outputs(windows, reference, batch, stiffness))

    def _member_outputs(
        self, windows: np.ndarray, reference: np.ndarray | None, batch: int, stiffness: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every member's mu, log sigma (M, N, 3) and side (M, N, 2) for the windows (see :meth:`predict`)."""
        windows = np.asarray(windows, np.float32)
        width = len(self.columns)
        if windows.ndim != 3 or windows.shape[1:] != (self.window, width):
            raise ValueError(f"windows must be (N, {self.window}, {width}), got {windows.shape}")
        if reference is not None:
            reference = np.asarray(reference, np.float32)
            if reference.shape != windows.shape:
                raise ValueError(
                    f"reference must hold one row per window column, {windows.shape}, got {reference.shape}"
                )
        if (stiffness is None) != (self.stiffness is None) or (
            stiffness is not None and np.shape(stiffness) != (len(windows), self.window, len(STIFFNESS_COLUMNS))
        ):
            raise ValueError(
                f"this temporal estimator reads {'a' if self.stiffness is not None else 'no'} stiffness input: "
                f"give stiffness (N, {self.window}, 2) only then (predict_rows builds it from recorded flights)"
            )
        windows = input_features(windows, reference, self.shift, self.relative, stiffness)
        parts = []
        with torch.no_grad():
            for start in range(0, len(windows), batch):
                x = (windows[start : start + batch] - self.input_mean) / self.input_std
                mu, log_sigma, side = self.net(torch.from_numpy(np.ascontiguousarray(x.transpose(0, 2, 1))))
                parts.append((mu.numpy(), log_sigma.numpy(), side.numpy()))
        mu, log_sigma, side = (np.concatenate([p[k] for p in parts], axis=1) for k in range(3))
        return mu, log_sigma, side

    def mixture(self, mu: np.ndarray, log_sigma: np.ndarray, side: np.ndarray) -> TemporalEstimate:
        """The ensemble's estimate from every member's outputs: ``mu`` and ``log_sigma`` (M, N, 3) of
        ln(d / d_cap), ``side`` (M, N, 2); the members' mixture, then the temperatures."""
        mean, sigma = np.empty(mu.shape[1:], mu.dtype), np.empty(mu.shape[1:])
        unit_side = np.empty(side.shape[1:], side.dtype)
        mix_members(mu, log_sigma, side, self.temperature, mean, sigma, unit_side)
        return TemporalEstimate(mean, sigma, unit_side, mu, self.d_cap, self.z)

    # ---------------------------------------------------------------- files
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        with atomic_path(path) as tmp:
            torch.save(
                {
                    "format": "ipe-gym temporal estimator 1",
                    "state": self.net.state_dict(),
                    "settings": self.settings.model_dump(),
                    "channels": {k: list(v) for k, v in self.channels.items()},
                    "input_mean": torch.from_numpy(self.input_mean),
                    "input_std": torch.from_numpy(self.input_std),
                    "d_cap": self.d_cap,
                    "control_hz": self.control_hz,
                    "temperature": torch.from_numpy(self.temperature.astype(np.float64)),
                    "meta": self.meta,
                    **({} if self.lag is None else {"lag": torch.from_numpy(self.lag.astype(np.float64))}),
                },
                tmp,
            )
        return path

    @classmethod
    def load(cls, path: str | Path) -> TemporalEstimator:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"temporal estimator {path} does not exist: train one with 'ipe-gym models'")
        try:
            saved = torch.load(path, weights_only=True)
            if saved.get("format") != "ipe-gym temporal estimator 1":
                raise ValueError("not a temporal estimator checkpoint")
            # checkpoints from before these settings have none, and were trained without them
            older = {"side_shift": False, "relative_motors": False, "reference_s": 0.0, "stiffness_s": 0.0}
            settings = validate_config(TemporalSettings, {**older, **saved["settings"]}, "settings")
            channels = {k: tuple(v) for k, v in saved["channels"].items()}
            net = TemporalNet(len(saved["input_mean"]), settings)
            net.load_state_dict(saved["state"])
        except (RuntimeError, KeyError, ValueError, TypeError, AttributeError, EOFError, pickle.UnpicklingError) as exc:
            raise ValueError(f"{path} is not a readable temporal estimator checkpoint ({first_line(exc)})") from None
        return cls(
            net,
            settings,
            channels,
            saved["input_mean"].numpy(),
            saved["input_std"].numpy(),
            saved["d_cap"],
            saved["control_hz"],
            saved["temperature"].numpy(),
            saved.get("meta"),
            saved["lag"].numpy() if "lag" in saved else None,
        )


# -------------------------------------------------------------------- training
def _loss(
    mu: torch.Tensor,
    log_sigma: torch.Tensor,
    side: torch.Tensor,
    target: torch.Tensor,
    censored: torch.Tensor,
    true_side: torch.Tensor,
    has_wall: torch.Tensor,
) -> torch.Tensor:
    """Tobit negative log-likelihood of ln(d / d_cap) plus the wall side's 1 - cos."""
    sigma = log_sigma.exp()
    z = (target - mu) / sigma
    exact = 0.5 * z**2 + log_sigma
    above = -torch.special.log_ndtr(-z)  # -log P(d >= cap) with z = (cap - mu) / sigma
    nll = torch.where(censored, above, exact).mean()
    cos = (side * true_side).sum(-1) / (side.norm(dim=-1) + 1e-6)
    wall = ((1.0 - cos) * has_wall).sum() / (has_wall.sum() * side.shape[0] + 1e-6)
    return nll + wall


def _validation_trials(
    group: np.ndarray,
    train_rows: np.ndarray,
    fraction: float,
    rng: np.random.Generator,
    source: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(fit_rows, val_rows): ``fraction`` of the trials of ``train_rows`` (with ``source``, of each dataset's)."""
    strata = [train_rows] if source is None else [train_rows[source[train_rows] == k] for k in np.unique(source)]
    held = [np.empty(0, group.dtype)]
    for trials in (np.unique(group[rows]) for rows in strata):
        held.append(rng.permutation(trials)[: max(1, int(round(fraction * len(trials)))) if len(trials) > 1 else 0])
    inside = np.isin(group[train_rows], np.concatenate(held))
    return train_rows[~inside], train_rows[inside]


def validation_split(
    data: WindowedData, train_rows: np.ndarray, settings: TemporalSettings, rng: np.random.Generator | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(fit_rows, val_rows) of :func:`train_temporal`, drawn from ``rng`` (default: its first, from the seed)."""
    source = data.source if settings.validation_by_dataset else None
    rng = np.random.default_rng(settings.seed) if rng is None else rng
    return _validation_trials(data.group, train_rows, settings.validation_fraction, rng, source)


def train_temporal(
    data: WindowedData,
    train_rows: np.ndarray,
    channels: Mapping[str, Sequence[str]],
    d_cap: float,
    control_hz: float,
    settings: TemporalSettings | None = None,
    progress: bool = True,
    meta: Mapping[str, Any] | None = None,
) -> TemporalEstimator:
    """Train on the windows ending at ``train_rows`` (whole trials); the temperature is fitted on
    ``validation_fraction`` of those trials, held out from the gradient steps."""
    settings = settings or TemporalSettings()
    torch.manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    fit_rows, val_rows = validation_split(data, train_rows, settings, rng)
    length = window_length(settings, control_hz)
    shift = side_shift_columns(channels, settings.side_shift)
    relative = relative_columns(channels, settings.relative_motors)
    count = reference_rows(settings.reference_s, control_hz)
    stiff = stiffness_columns(channels, settings.stiffness_s > 0)
    span = stiffness_span(settings, control_hz)

    def inputs(rows: np.ndarray, length: int) -> np.ndarray:
        stiffness = None if stiff is None else data.stiffness_windows(rows, length, stiff, span, 1.0 / control_hz)
        windows, reference = data.windows(rows, length), data.reference_windows(rows, length, count)
        return input_features(windows, reference, shift, relative, stiffness)

    features = inputs(fit_rows, 1)[:, 0]
    mean, std = features.mean(axis=0), features.std(axis=0)
    std = np.where(std > 1e-6, std, 1.0).astype(np.float32)
    net = TemporalNet(features.shape[1], settings)
    optimizer = torch.optim.AdamW(net.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay)
    rows = fit_rows[:: settings.stride]
    steps = settings.epochs * math.ceil(len(rows) / settings.batch_size)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimizer, settings.learning_rate, total_steps=steps)
    target = np.log(np.clip(data.distance, 1e-3, d_cap) / d_cap)  # 0 at the cap
    censored = data.distance >= d_cap - CENSOR_TOLERANCE
    has_wall = (~censored[:, 2]) & (np.linalg.norm(data.wall_side, axis=1) > 0.5)
    bar = tqdm(total=steps, desc="training the temporal estimator", unit="step", disable=not progress)
    net.train()
    for _ in range(settings.epochs):
        order = rng.permutation(rows)
        for start in range(0, len(order), settings.batch_size):
            batch = order[start : start + settings.batch_size]
            x = (inputs(batch, length) - mean) / std
            mu, log_sigma, side = net(torch.from_numpy(np.ascontiguousarray(x.transpose(0, 2, 1), np.float32)))
            loss = _loss(
                mu,
                log_sigma,
                side,
                torch.from_numpy(target[batch]).float(),
                torch.from_numpy(censored[batch]),
                torch.from_numpy(data.wall_side[batch]).float(),
                torch.from_numpy(has_wall[batch]).float(),
            )
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            schedule.step()
            bar.update()
            bar.set_postfix(loss=f"{loss.item():.3f}", refresh=False)
    bar.close()
    estimator = TemporalEstimator(net, settings, channels, mean, std, d_cap, control_hz, meta=meta)
    if len(val_rows):
        estimate = estimator.predict_rows(data, val_rows)
        estimator.temperature = fit_temperature(estimate, data.distance[val_rows], settings.interval)
        estimator.lag = fit_lag(estimate, data.distance[val_rows], data.group[val_rows], control_hz, val_rows)
    return estimator
