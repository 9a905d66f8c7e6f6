"""The compiled readout of observation channels: every built-in channel's value in one kernel call.

A channel whose value is one of a few elementwise operations on arrays that live as long as its env
(the simulator's state, the task's goals) declares it with :meth:`Channel.compiled
<ipe_gym.envs.channels.Channel.compiled>` as a :class:`CompiledRead`. An :class:`ObservationReadout`
gathers the reads of several channels into one table and computes them all in one call of
one kernel, ``_read_all``. A single env's step read its eight channels one kernel call at a time in about
70 us, three times what the same calls took back to back: between two of MuJoCo's steps the
channels' code and data had left the caches. One call keeps that cost to one kernel.

The operations (vehicle i, element c of the channel's k; ``a``, ``b`` its first and second source):

- ``COPY``: a[i, c];
- ``CLIP``: a[i, c] clipped to [-limit, limit];
- ``WRAPPED_DIFFERENCE``: a[i, c] - b[i, c] wrapped to [-pi, pi);
- ``SIDE_MEANS``: the mean of a[i, r] over the rotors r that row c of the integer table lists (-1 pads);
- ``GOAL_DIFFERENCE``: a[i, 3 g + c] - b[i, c], clipped, where g is the integer table's entry i (the
  active goal's index, read as the task updates it) and a holds each vehicle's goals, (n, goals * 3).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ipe_gym.flight.rotations import wrap
from ipe_gym.kernels import kernel

COPY, CLIP, WRAPPED_DIFFERENCE, SIDE_MEANS, GOAL_DIFFERENCE = range(5)
_CODES = (COPY, CLIP, WRAPPED_DIFFERENCE, SIDE_MEANS, GOAL_DIFFERENCE)
# the source and integer tuples are padded to these lengths, so the kernel compiles (and caches)
# once for every combination of channels
MAX_SOURCES, MAX_TABLES = 16, 4
# columns of a row of the op table
_CODE, _A, _B, _K, _OFFSET, _TABLE, _TABLE_COLUMNS = range(7)


@dataclass(frozen=True)
class CompiledRead:
    """A channel's value as one operation of the compiled readout (module docstring).

    ``sources``: its one or two arrays, (n, m) float64 and C-contiguous, which their owner updates
    in place for as long as the env lives (the readout keeps references to them). ``limit``: the
    bound of ``CLIP`` and ``GOAL_DIFFERENCE``. ``table``: the op's int64 table, 2-D for
    ``SIDE_MEANS`` (one row of rotor indices per element), 1-D for ``GOAL_DIFFERENCE`` (each
    vehicle's active goal index, read live)."""

    code: int
    sources: tuple[np.ndarray, ...]
    limit: float = np.inf
    table: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.code not in _CODES:
            raise ValueError(f"unknown compiled-read code {self.code!r}")
        need = 2 if self.code in (WRAPPED_DIFFERENCE, GOAL_DIFFERENCE) else 1
        if len(self.sources) != need:
            raise ValueError(f"compiled read {self.code} takes {need} source array(s), got {len(self.sources)}")
        for array in self.sources:
            if array.dtype != np.float64 or array.ndim != 2 or not array.flags.c_contiguous:
                raise ValueError("a compiled read's sources must be 2-D, C-contiguous float64 arrays")
        if (self.table is None) != (self.code not in (SIDE_MEANS, GOAL_DIFFERENCE)):
            raise ValueError(f"compiled read {self.code}: a table is needed exactly for SIDE_MEANS and GOAL_DIFFERENCE")
        if self.table is not None and (self.table.dtype != np.int64 or not self.table.flags.c_contiguous):
            raise ValueError("a compiled read's table must be a C-contiguous int64 array")


@kernel
def _read_all(
    ops: np.ndarray,
    limits: np.ndarray,
    sources: tuple[np.ndarray, ...],
    tables: tuple[np.ndarray, ...],
    n: int,
    out: np.ndarray,
) -> None:
    """Every op of ``ops`` for vehicles 0..n-1 into ``out`` (n * width,): channel after channel, each
    channel's (n, k) block row by row, so that it is a contiguous (n, k) array within ``out``."""
    for o in range(ops.shape[0]):
        code, k, offset = ops[o, _CODE], ops[o, _K], ops[o, _OFFSET]
        a, b = sources[ops[o, _A]], sources[ops[o, _B]]
        table, columns, limit = tables[ops[o, _TABLE]], ops[o, _TABLE_COLUMNS], limits[o]
        for i in range(n):
            base = n * offset + i * k
            for c in range(k):
                if code == COPY:
                    value = a[i, c]
                elif code == CLIP:
                    value = min(max(a[i, c], -limit), limit)
                elif code == WRAPPED_DIFFERENCE:
                    value = wrap(a[i, c] - b[i, c])
                elif code == SIDE_MEANS:
                    total, count = 0.0, 0
                    for m in range(columns):
                        r = table[c * columns + m]
                        if r >= 0:
                            total += a[i, r]
                            count += 1
                    value = total / count
                else:  # GOAL_DIFFERENCE
                    value = min(max(a[i, 3 * table[i] + c] - b[i, c], -limit), limit)
                out[base + c] = value


class ObservationReadout:
    """The compiled reads ``reads``, (name, k, :class:`CompiledRead`) for each channel, laid out one
    after another: ``run`` fills a flat (n * width,) array with each channel's (n, k) block in
    turn, row by row, and ``slices[name]`` is that block's span (n * k entries)."""

    def __init__(self, reads: Sequence[tuple[str, int, CompiledRead]], n: int):
        self.n = n
        sources: list[np.ndarray] = []
        tables: list[np.ndarray] = []
        rows, limits, self.slices = [], [], {}
        offset = 0

        def slot(items: list[np.ndarray], array: np.ndarray, limit: int, what: str) -> int:
            for j, held in enumerate(items):
                if held is array:
                    return j
            if len(items) == limit:
                raise ValueError(f"the compiled readout holds at most {limit} {what}")
            items.append(array)
            return len(items) - 1

        for name, k, read in reads:
            for array in read.sources:
                if array.shape[0] != n:
                    raise ValueError(f"channel '{name}': a source has {array.shape[0]} rows for {n} vehicles")
            a = slot(sources, read.sources[0], MAX_SOURCES, "source arrays")
            b = slot(sources, read.sources[-1], MAX_SOURCES, "source arrays")
            table, columns = 0, 0
            if read.table is not None:
                flat = read.table.reshape(-1)  # a view: a live 1-D table stays live
                table = slot(tables, flat, MAX_TABLES, "integer tables")
                columns = read.table.shape[1] if read.table.ndim == 2 else 1
            rows.append((read.code, a, b, k, offset, table, columns))
            limits.append(read.limit)
            self.slices[name] = slice(n * offset, n * (offset + k))
            offset += k
        self.width = offset
        self._ops = np.array(rows, dtype=np.int64).reshape(len(rows), 7)
        self._limits = np.array(limits, dtype=float)
        pad = np.zeros((n, 1))
        self._sources = tuple(sources + [pad] * (MAX_SOURCES - len(sources)))
        self._tables = tuple(tables + [np.zeros(1, dtype=np.int64)] * (MAX_TABLES - len(tables)))

    def run(self, out: np.ndarray) -> None:
        """Fill ``out`` (n * width,), float32 (or float64), with every channel's value now."""
        _read_all(self._ops, self._limits, self._sources, self._tables, self.n, out)


def side_means(command: np.ndarray, members: np.ndarray) -> np.ndarray:
    """(rows, groups) float64: each row's mean command over the rotors of each row of ``members``
    (groups, m) int64 (-1 pads), by the ``SIDE_MEANS`` of the ``motor_pairs`` channel, for a table of
    commands (rows, rotors) such as a flight log's, computed in float64 (the channel's is float32)."""
    read = CompiledRead(SIDE_MEANS, (np.ascontiguousarray(command, dtype=float),), table=members)
    readout = ObservationReadout([("side_means", len(members), read)], len(command))
    out = np.empty(len(command) * readout.width)
    readout.run(out)
    return out.reshape(len(command), readout.width)  # one channel: its block is all of out
