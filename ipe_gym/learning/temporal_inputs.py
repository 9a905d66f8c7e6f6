"""What the temporal estimator reads: its channels, the windows of recorded flights, and the side
shift (:mod:`ipe_gym.learning.temporal` is the network that reads them).

A window is the causal history of raw channel values before a row, the flight's first row repeated
before its start, as the online estimator fills its window at a reset. With the side shift the
network also reads two columns derived from the window and each row's reference, the mean of its
flight's first rows (:func:`input_features`, :meth:`WindowedData.reference_table`); the same
function builds them offline, in training and online.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ipe_gym.flight.rotations import heading_to_world
from ipe_gym.physics.surfaces import SURFACES

# the signals a real robot has: what it feels, and what its own flight stack commands and estimates
DEFAULT_CHANNELS = (
    "motor",
    "motor_pairs",
    "acc",
    "gyro",
    "att_err",
    "setpoint_error",
    "acc_command",
    "heading_velocity",
)
# the side shift's two inputs: each opposite side pair's difference less its value at the reset
SIDE_SHIFT_COLUMNS = ("shift_first_pair", "shift_second_pair")
# the vertical stiffness's two inputs (TemporalSettings.stiffness_s): the slope of the mean command
# against height over the last seconds (1/m), and how much height there was to fit it on (m)
STIFFNESS_COLUMNS = ("stiffness", "stiffness_excitation")
# m^2 per row: the slope's ridge, (1 mm)^2. A hover with no vertical motion has no slope to fit, and
# reads 0 rather than noise over nothing; the 1 cm dither's own 5e-5 m^2 is shrunk by 2 %
STIFFNESS_RIDGE = 1e-6


def side_shift_columns(channels: Mapping[str, Sequence[str]], enabled: bool = True) -> tuple[int, ...] | None:
    """Where the four ``motor_pairs`` columns sit among the channels' columns (None: no side shift).

    ``motor_pairs`` lists two opposite pairs of sides, one after the other (12 and 34, then 14 and
    23), so the two differences are columns 0 - 1 and 2 - 3 of the channel."""
    if not enabled:
        return None
    if "motor_pairs" not in channels or len(channels["motor_pairs"]) != 4:
        raise ValueError(
            "the temporal estimator's side_shift needs the motor_pairs channel (four side means); "
            "add it to the channels or train with side_shift=False"
        )
    first = [c for columns in channels.values() for c in columns].index(channels["motor_pairs"][0])
    return tuple(range(first, first + 4))


# the channels read less their value at the flight's start, its reference (TemporalSettings.relative_motors)
RELATIVE_CHANNELS = ("motor", "motor_pairs")


def relative_columns(channels: Mapping[str, Sequence[str]], enabled: bool = True) -> tuple[int, ...]:
    """Where the columns of RELATIVE_CHANNELS sit among the channels' columns (none when not ``enabled``)."""
    if not enabled:
        return ()
    names = [c for columns in channels.values() for c in columns]
    return tuple(names.index(c) for channel in RELATIVE_CHANNELS for c in channels.get(channel, ()))


def stiffness_columns(channels: Mapping[str, Sequence[str]], enabled: bool = True) -> tuple[int, ...] | None:
    """Where the four ``motor`` columns and the estimated vertical velocity (``heading_velocity``'s
    third column) sit among the channels' columns (None: no stiffness input)."""
    if not enabled:
        return None
    if len(channels.get("motor", ())) != 4 or len(channels.get("heading_velocity", ())) != 3:
        raise ValueError(
            "the temporal estimator's stiffness input needs the motor channel (four commands) and "
            "heading_velocity (the observer's velocity); add them to the channels or train with stiffness_s=0"
        )
    names = [c for columns in channels.values() for c in columns]
    return (*(names.index(c) for c in channels["motor"]), names.index(channels["heading_velocity"][2]))


def stiffness_features(command: np.ndarray, vertical_velocity: np.ndarray, dt: float) -> np.ndarray:
    """(N, 2) float32 from N stretches of L rows (N, L), oldest first: the slope of ``command``
    against the height ``vertical_velocity`` (m/s) integrates to, fitted with an intercept and a
    linear trend in time (1/m; ridge STIFFNESS_RIDGE), and the rms of that detrended height (m).

    Why. Near a ground the rotors' thrust grows as the vehicle descends and near a ceiling as it
    climbs, so as the vehicle moves up and down the mean command falls with height less steeply
    than in free air near a ground, and more steeply below a ceiling. The level alone cannot say
    which (both lower the command, by about the spread between flights), and a network reads a
    slope, a ratio of products of its inputs, badly. Hovering with the 1 cm, 0.5 Hz dither on the
    physical preset a 3 s window's slope reads about -0.37 1/m in free air, -0.47 to -0.54 1/m at
    2-4 R below a ceiling and about -0.19 1/m above a ground, and separates a ceiling from free air
    in 87-97 % of window pairs (docs/temporal/report.md, "The vertical stiffness as an input").
    The same arithmetic runs on recorded flights and in the loop (:class:`RunningStiffness`), per
    row, in float64."""
    command = np.asarray(command, np.float64)
    length = command.shape[1]
    time = np.arange(length) * dt
    time -= time.mean()
    height = np.cumsum(np.asarray(vertical_velocity, np.float64), axis=1) * dt
    height -= height.mean(axis=1, keepdims=True)
    height -= ((height * time).sum(axis=1) / (time * time).sum())[:, None] * time
    spread = (height * height).sum(axis=1)
    slope = ((command - command.mean(axis=1, keepdims=True)) * height).sum(axis=1) / (spread + length * STIFFNESS_RIDGE)
    return np.stack([slope, np.sqrt(spread / length)], axis=1).astype(np.float32)


def mean_command(rows: np.ndarray, columns: tuple[int, ...]) -> np.ndarray:
    """The mean of the four motor commands at ``columns[:4]`` of raw rows (..., C), in float64."""
    a, b, c, d = (rows[..., k].astype(np.float64) for k in columns[:4])
    return (a + b + c + d) / 4.0


class RunningStiffness:
    """Each vehicle's stiffness input in the loop: the last ``length`` rows of its mean command and
    vertical velocity, a fresh vehicle's first row repeated before it (as the offline windows repeat
    a trial's first row), and ``value``, :func:`stiffness_features` on them (n, 2), the current one."""

    def __init__(self, n: int, columns: tuple[int, ...], length: int, dt: float):
        self.columns, self.dt = columns, dt
        self.command = np.zeros((n, length))
        self.velocity = np.zeros((n, length))
        self.value = np.zeros((n, 2), np.float32)

    def update(self, row: np.ndarray, fresh: np.ndarray) -> np.ndarray:
        """Take each vehicle's newest raw row (n, C); ``fresh`` (n,) marks those reset since their last row."""
        command, velocity = mean_command(row, self.columns), row[:, self.columns[4]].astype(np.float64)
        self.command[:, :-1], self.velocity[:, :-1] = self.command[:, 1:], self.velocity[:, 1:]
        self.command[:, -1], self.velocity[:, -1] = command, velocity
        self.command[fresh], self.velocity[fresh] = command[fresh, None], velocity[fresh, None]
        self.value = stiffness_features(self.command, self.velocity, self.dt)
        return self.value


def reference_rows(seconds: float, control_hz: float) -> int:
    """How many of a flight's first rows its reference averages (at least the first row alone)."""
    return max(1, int(round(seconds * control_hz)))


class RunningReference:
    """Each vehicle's reference in the loop: the mean of its first ``count`` rows since its reset,
    summed in float64 in arrival order, as :meth:`WindowedData.reference_table` sums a recorded
    flight's (so the two are bitwise equal). ``value`` (n, width) float32 is the current one."""

    def __init__(self, n: int, width: int, count: int):
        self.count = count
        self.value = np.zeros((n, width), np.float32)
        self.sum = np.zeros((n, width), np.float64)
        self.seen = np.zeros(n, np.int64)

    def update(self, row: np.ndarray, fresh: np.ndarray) -> np.ndarray:
        """Take each vehicle's newest raw row (n, width); ``fresh`` (n,) marks those reset since
        their last row, whose sums restart. Returns ``value``."""
        self.sum[fresh], self.seen[fresh] = 0.0, 0
        early = self.seen < self.count  # still averaging their first rows
        if early.any():
            self.sum[early] += row[early]
            self.seen[early] += 1
            self.value[early] = self.sum[early] / self.seen[early, None]
        return self.value


def input_features(
    windows: np.ndarray,
    reference: np.ndarray | None,
    shift: tuple[int, ...] | None,
    relative: tuple[int, ...] = (),
    stiffness: np.ndarray | None = None,
) -> np.ndarray:
    """The network's inputs: the windows (N, W, C), the ``relative`` columns less the reference,
    then, with a side shift, two more columns, then the ``stiffness`` inputs of every window column
    (N, W, 2; :func:`stiffness_features`) when given. ``reference`` is one row per window (N, C) or
    one per window column (N, W, C), as :meth:`WindowedData.reference_windows` gives it.

    Relative motor commands: each flight's hover command is set by its payload, battery and motors,
    0.021 apart (std over the recipe's flights, physical preset), about half the ground's change at
    2 R (0.041) and near the ceiling's (0.025). A network that reads the raw level learns it per
    flight; less the flight's start (in free air), the change is the surface's (and the battery's
    slow sag).

    The side shift is (p_a - p_b)(t) - (p_a - p_b)(start) for both opposite pairs a, b of
    ``motor_pairs``, where the start is the flight's reference. A wall pulls the near pair's thrust,
    so the differences move as it nears. But each flight's mismatched motors and offset payload
    also set the differences, by about 0.02 (std over flights, physical preset), as much as a wall
    at 2 R. That part is fixed for the flight, so subtracting the flight's start (in free air)
    leaves the wall: 0.017 +- 0.001 at 3 R, 0.004 at 6 R, measured hovering. One row's differences
    also carry the wake's noise: hovering, the first row is off the flight's free-air mean by a
    median 0.0035, a bias for the whole flight when the start is one row; the mean of the first
    second's rows is off by 0.0011 (docs/temporal/report.md, "An averaged reference")."""
    if stiffness is not None:
        return np.concatenate(
            [input_features(windows, reference, shift, relative), stiffness.astype(windows.dtype)], axis=2
        )
    if shift is None and not relative:
        return windows
    if reference is None:
        raise ValueError(
            "this temporal estimator also reads each window's reference (the mean of its flight's first "
            "rows): use TemporalEstimator.predict_rows on recorded flights, or OnlineTemporal in the loop"
        )
    if reference.ndim == 2:
        reference = reference[:, None, :]
    features = windows
    if relative:
        columns = list(relative)
        features = windows.copy()
        features[..., columns] -= reference[..., columns]
    if shift is None:
        return features
    a, b, c, d = shift
    now = np.stack([windows[..., a] - windows[..., b], windows[..., c] - windows[..., d]], axis=-1)
    start = np.stack([reference[..., a] - reference[..., b], reference[..., c] - reference[..., d]], axis=-1)
    return np.concatenate([features, (now - start).astype(windows.dtype)], axis=2)


@dataclass(frozen=True)
class WindowedData:
    """Rows of one or more datasets, and where each row's window starts.

    ``inputs`` (rows, C) raw channel values; ``group`` (rows,) a trial id unique across files;
    ``first`` (rows,) the row index of its trial's first row; ``distance`` (rows, 3) m and
    ``wall_side`` (rows, 2) the true heading-frame wall side (zero for none)."""

    inputs: np.ndarray
    group: np.ndarray
    first: np.ndarray
    distance: np.ndarray
    wall_side: np.ndarray
    source: np.ndarray  # (rows,) index of the dataset each row came from
    _reference_cache: dict[int, np.ndarray] = field(default_factory=dict, init=False, repr=False, compare=False)
    _stiffness_cache: dict[tuple, np.ndarray] = field(default_factory=dict, init=False, repr=False, compare=False)

    def trials(self) -> list[tuple[int, int]]:
        """(start, end) of every trial's rows, start..end-1. A trial's rows are contiguous, so
        ``first`` does not decrease (as :func:`windowed_data` builds it)."""
        starts = np.unique(self.first)
        return [(int(start), int(np.searchsorted(self.first, start, side="right"))) for start in starts]

    def window_index(self, rows: np.ndarray, length: int) -> np.ndarray:
        """(len(rows), length): the row each window column holds (its trial's first before its start)."""
        back = np.arange(-length + 1, 1)
        return np.maximum(rows[:, None] + back[None, :], self.first[rows][:, None])

    def windows(self, rows: np.ndarray, length: int) -> np.ndarray:
        """(len(rows), length, C): the rows before each (oldest first), the trial's first row
        repeated before its start (as the online estimator fills its window at reset)."""
        return self.inputs[self.window_index(rows, length)]

    def reference_table(self, count: int) -> np.ndarray:
        """(rows, C) float32, read-only: each row's reference, the mean of its trial's first ``count``
        rows, or of its rows so far when it is earlier (causal, as :class:`OnlineTemporal
        <ipe_gym.learning.temporal_online.OnlineTemporal>` sums them, in float64; :meth:`trials`).
        Cached per count."""
        if count not in self._reference_cache:
            table = self.inputs[self.first].copy()
            if count > 1:
                for start, end in self.trials():
                    head = self.inputs[start : min(start + count, end)].astype(np.float64)
                    running = np.cumsum(head, axis=0) / np.arange(1, len(head) + 1)[:, None]
                    table[start : start + len(head)] = running
                    table[start + len(head) : end] = running[-1]
            table.setflags(write=False)
            self._reference_cache[count] = table
        return self._reference_cache[count]

    def reference_windows(self, rows: np.ndarray, length: int, count: int) -> np.ndarray:
        """(len(rows), length, C): the reference of each window column's row (:meth:`reference_table`)."""
        return self.reference_table(count)[self.window_index(rows, length)]

    def stiffness_table(self, columns: tuple[int, ...], length: int, dt: float) -> np.ndarray:
        """(rows, 2) float32, read-only: each row's stiffness inputs (:func:`stiffness_features`) over
        its last ``length`` rows, its trial's first row repeated before the start (causal, as
        :class:`RunningStiffness` computes them in the loop). Cached per (columns, length, dt)."""
        key = (columns, length, dt)
        if key not in self._stiffness_cache:
            table = np.empty((len(self.inputs), 2), np.float32)
            for start, end in self.trials():
                trial = self.inputs[start:end]
                padded = np.concatenate([np.repeat(trial[:1], length - 1, axis=0), trial])
                command = np.lib.stride_tricks.sliding_window_view(mean_command(padded, columns), length)
                velocity = np.lib.stride_tricks.sliding_window_view(padded[:, columns[4]], length)
                table[start:end] = stiffness_features(np.ascontiguousarray(command), np.ascontiguousarray(velocity), dt)
            table.setflags(write=False)
            self._stiffness_cache[key] = table
        return self._stiffness_cache[key]

    def stiffness_windows(
        self, rows: np.ndarray, length: int, columns: tuple[int, ...], span: int, dt: float
    ) -> np.ndarray:
        """(len(rows), length, 2): the stiffness inputs of each window column's row over ``span`` rows."""
        return self.stiffness_table(columns, span, dt)[self.window_index(rows, length)]


def windowed_data(datasets: Sequence[Any], channels: Mapping[str, Sequence[str]]) -> WindowedData:
    """Stack datasets (:class:`ipe_gym.data.collection.Dataset`) that all recorded ``channels``."""
    columns = [c for names in channels.values() for c in names]
    inputs, group, first, distance, side, source = [], [], [], [], [], []
    offset = 0
    for k, data in enumerate(datasets):
        missing = [c for c in columns if c not in data.columns]
        if missing:
            name = data.metadata.get("env_id", f"dataset {k}")
            raise ValueError(
                f"{name} did not record {', '.join(missing)}: collect it with --channels {','.join(channels)}"
            )
        trial = data.columns["trial"].astype(np.int64)
        starts = np.r_[0, np.flatnonzero(np.diff(trial)) + 1]
        run = np.repeat(starts, np.diff(np.r_[starts, len(trial)]))
        inputs.append(np.stack([data.columns[c] for c in columns], axis=1).astype(np.float32))
        group.append(trial + 1_000_000 * k)
        first.append(run + offset)
        distance.append(np.stack([data.columns[f"d_{s}"] for s in SURFACES], axis=1))
        yaw = data.columns["yaw"]
        wx, wy = data.columns["wall_dir_x"], data.columns["wall_dir_y"]
        side.append(np.stack(heading_to_world(wx, wy, -yaw), axis=1))
        source.append(np.full(len(trial), k))
        offset += len(trial)
    return WindowedData(
        np.concatenate(inputs),
        np.concatenate(group),
        np.concatenate(first),
        np.concatenate(distance),
        np.concatenate(side),
        np.concatenate(source),
    )


def held_out_rows(data: WindowedData, seed: int) -> np.ndarray:
    """(rows,) bool: each stacked dataset's test trials, by the sweep's split of the DNN data
    (:func:`ipe_gym.learning.split.split_by_trial` with its default 70 % and ``seed``), so a DNN
    run's test trials are the estimator's too."""
    from ipe_gym.learning.split import split_by_trial

    test = np.zeros(len(data.group), bool)
    for k in np.unique(data.source):
        mine = data.source == k
        test[mine] = split_by_trial(data.group[mine], seed=seed)[1]  # groups: the trial ids, offset per dataset
    return test
