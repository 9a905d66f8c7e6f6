"""The Crazyflie's flight-log formats: the uSD-card event log and the cfclient CSV log, decoded into
logged variables (:func:`read_log`) for :mod:`ipe_gym.data.crazyflie`, and written back
(:func:`write_usd_log`, :func:`write_cfclient_csv`; for tests and examples: no real log ships with
ipe-gym). The decoders are written here from the published formats:

- **uSD-card event log** (``log00`` ... of the Bitcraze micro-SD deck; format of
  ``tools/usdlog/cfusdlog.py`` and ``src/deck/drivers/src/usddeck.c`` in crazyflie-firmware), all
  little-endian: a header of ``uint8`` magic ``0xBC``, ``uint16`` version (1 or 2), ``uint16``
  number of event types, then per event type its ``uint16`` id, its NUL-terminated name
  (``fixedFrequency`` for the periodic log, id 0xFFFF; else the event trigger's, e.g. ``estPose``)
  and a ``uint16`` count of variables, each a NUL-terminated ``group.name(t)`` with ``t`` a
  Python ``struct`` code (``B b H h I i f e``). Then the events, each ``uint16`` id, a timestamp
  (version 1: ``uint32`` ms; version 2: ``uint64`` us, both on the Crazyflie's clock) and the
  variables packed with those codes. A log the firmware closed ends with the ``uint32`` CRC-32
  (zlib's) of every byte before it. A file that ends early (no CRC, or cut inside an event) or
  whose CRC does not match is refused, unless ``allow_truncated`` keeps the events complete
  before the cut. An event id the header does not declare means a damaged file: refused.
- **cfclient CSV** (the client's "log to file": one file per log block, ``Timestamp`` in ms of the
  Crazyflie's clock, then one column per variable, named ``group.name``), a single file or the
  folder cfclient writes per session, whose ``.csv`` files are one flight on one clock. A last row
  cut short is refused unless ``allow_truncated`` drops it.

A variable logged in several events or files is taken from the one with the most samples.
"""

from __future__ import annotations

import csv
import hashlib
import io
import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

USD_MAGIC = 0xBC
USD_VERSIONS = (1, 2)
USD_TYPE_CODES = "BbHhIife"  # uint8, int8, uint16, int16, uint32, int32, float32, float16
FIXED_FREQUENCY_EVENT = ("fixedFrequency", 0xFFFF)


@dataclass(frozen=True)
class Series:
    """One logged variable: ``time`` (s, the Crazyflie's clock, strictly increasing) and ``values``."""

    time: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class CrazyflieLog:
    """A decoded log: where it came from, its format, and every variable it logs."""

    path: Path
    format: str  # "usd-v1", "usd-v2" or "cfclient-csv"
    variables: dict[str, Series]
    truncated: bool  # it ended early and the complete part was kept (allow_truncated)
    sha256: str


@dataclass(frozen=True)
class UsdEvent:
    """The records of one event type, for :func:`write_usd_log`.

    ``variables``: (name, struct code) pairs, e.g. ``("acc.x", "f")``; ``time`` (n,) s;
    ``values`` (n, len(variables))."""

    name: str
    event_id: int
    variables: tuple[tuple[str, str], ...]
    time: np.ndarray
    values: np.ndarray


# ------------------------------------------------------------------ uSD-card event log
def _read_name(data: bytes, start: int, source: str) -> tuple[str, int]:
    end = data.find(b"\0", start)
    if end < 0:
        raise ValueError(f"{source} is truncated inside its header (a name has no terminating NUL)")
    try:
        return data[start:end].decode("utf-8"), end + 1
    except UnicodeDecodeError:
        raise ValueError(
            f"{source} is not a Crazyflie uSD log: its header holds a name that is not UTF-8 (byte {start})"
        ) from None


def _unpack_header(fmt: str, data: bytes, at: int, source: str) -> tuple[Any, ...]:
    if at + struct.calcsize(fmt) > len(data):
        raise ValueError(f"{source} is truncated inside its header (byte {at})")
    return struct.unpack_from(fmt, data, at)


def decode_usd_log(
    data: bytes, source: str = "the log", allow_truncated: bool = False
) -> tuple[int, dict[str, dict[str, np.ndarray]], bool]:
    """(version, events, truncated) of the bytes of a uSD-card event log (module docstring).

    ``events`` maps each event type's name to ``{"timestamp": (n,) s, <variable>: (n,) values}``;
    types with no record are left out. ``truncated`` says the log ended early and
    ``allow_truncated`` kept its complete events; without it an early end raises ValueError, as
    do a damaged file and a CRC mismatch. ``source`` names the log in messages."""
    if not data:
        raise ValueError(f"{source} is empty")
    if data[0] != USD_MAGIC:
        raise ValueError(f"{source} is not a Crazyflie uSD log: it starts with byte 0x{data[0]:02X}, not 0xBC")
    version, n_types = _unpack_header("<HH", data, 1, source)
    if version not in USD_VERSIONS:
        raise ValueError(f"{source} is a uSD log of version {version}; this decoder reads versions 1 and 2")
    at = 5
    types: dict[int, tuple[str, list[str], struct.Struct]] = {}
    for _ in range(n_types):
        (event_id,) = _unpack_header("<H", data, at, source)
        name, at = _read_name(data, at + 2, source)
        (n_variables,) = _unpack_header("<H", data, at, source)
        at += 2
        names, codes = [], "<"
        for _ in range(n_variables):
            entry, at = _read_name(data, at, source)
            # "group.name(t)": the name, then the struct code in parentheses
            if len(entry) < 4 or entry[-3] != "(" or entry[-1] != ")" or entry[-2] not in USD_TYPE_CODES:
                raise ValueError(
                    f"{source} is damaged: event '{name}' declares the variable {entry!r}, not "
                    f"'group.name(t)' with t one of {' '.join(USD_TYPE_CODES)}"
                )
            names.append(entry[:-3])
            codes += entry[-2]
        if event_id in types:
            raise ValueError(f"{source} is damaged: its header declares event id {event_id} twice")
        types[event_id] = (name, names, struct.Struct(codes))
    head = struct.Struct("<HI" if version == 1 else "<HQ")
    tick = 1e-3 if version == 1 else 1e-6  # s per timestamp unit
    rows: dict[int, list[tuple[Any, ...]]] = {event_id: [] for event_id in types}
    stamps: dict[int, list[int]] = {event_id: [] for event_id in types}
    cut = None  # why the log ended early, None when it ended with a matching CRC
    while True:
        remaining = len(data) - at
        if remaining == 4:  # no record is this short: the CRC the firmware writes when logging stops
            (stored,) = struct.unpack_from("<I", data, at)
            if zlib.crc32(data[:at]) != stored:
                cut = "its CRC does not match (the file is damaged, or cut 4 bytes into a record)"
            break
        if remaining == 0:
            cut = "it ends without the CRC the firmware writes when logging stops"
            break
        if remaining < head.size:
            cut = f"it ends {remaining} bytes into a record (byte {at})"
            break
        event_id, stamp = head.unpack_from(data, at)
        if event_id not in types:
            raise ValueError(
                f"{source} is damaged: byte {at} starts a record of event id {event_id}, which its "
                f"header does not declare (it declares {', '.join(map(str, sorted(types)))})"
            )
        layout = types[event_id][2]
        if remaining < head.size + layout.size:
            cut = f"it ends inside a '{types[event_id][0]}' record (byte {at})"
            break
        rows[event_id].append(layout.unpack_from(data, at + head.size))
        stamps[event_id].append(stamp)
        at += head.size + layout.size
    if cut is not None and not allow_truncated:
        complete = sum(len(r) for r in rows.values())
        raise ValueError(
            f"{source} is truncated: {cut}; pass --allow-truncated (allow_truncated=True) to import "
            f"the {complete} complete records before the cut"
        )
    events: dict[str, dict[str, np.ndarray]] = {}
    for event_id, (name, names, _) in types.items():
        if not rows[event_id]:
            continue
        values = np.array(rows[event_id], dtype=float).reshape(len(rows[event_id]), len(names))
        event = {"timestamp": np.array(stamps[event_id], dtype=float) * tick}
        event.update({variable: values[:, k] for k, variable in enumerate(names)})
        events[name] = event
    return version, events, cut is not None


def write_usd_log(path: str | Path, events: Sequence[UsdEvent], version: int = 2, close: bool = True) -> Path:
    """Write a uSD-card event log of ``events`` (module docstring), records in time order.

    ``close=False`` leaves out the final CRC, as in a log whose logging never stopped. For tests
    and examples: this is the format the Crazyflie writes, not a format ipe-gym needs."""
    if version not in USD_VERSIONS:
        raise ValueError(f"version must be one of {USD_VERSIONS}, got {version}")
    out = bytearray(struct.pack("<BHH", USD_MAGIC, version, len(events)))
    records = []
    for event in events:
        out += struct.pack("<H", event.event_id) + event.name.encode() + b"\0"
        out += struct.pack("<H", len(event.variables))
        for name, code in event.variables:
            if code not in USD_TYPE_CODES:
                raise ValueError(f"variable {name!r}: struct code {code!r} is not one of {USD_TYPE_CODES}")
            out += f"{name}({code})".encode() + b"\0"
        layout = struct.Struct("<" + "".join(code for _, code in event.variables))
        values = np.asarray(event.values).reshape(len(event.time), len(event.variables))
        integer = [code not in "fe" for _, code in event.variables]
        for t, row in zip(np.asarray(event.time, dtype=float), values, strict=True):
            stamp = int(round(t * (1e3 if version == 1 else 1e6)))
            packed = layout.pack(*[int(round(v)) if whole else float(v) for v, whole in zip(row, integer, strict=True)])
            records.append((stamp, event.event_id, packed))
    head = struct.Struct("<HI" if version == 1 else "<HQ")
    for stamp, event_id, packed in sorted(records, key=lambda r: r[0]):  # stable: same-time records keep their order
        out += head.pack(event_id, stamp) + packed
    if close:
        out += struct.pack("<I", zlib.crc32(bytes(out)))
    path = Path(path)
    path.write_bytes(bytes(out))
    return path


# ------------------------------------------------------------------ cfclient CSV
def _read_csv(path: Path, allow_truncated: bool) -> tuple[dict[str, Series], bool]:
    """The variables of one cfclient CSV file and whether a cut-short last row was dropped."""
    text = path.read_text(errors="replace")
    lines = text.splitlines()
    if not lines or not lines[0].startswith("Timestamp"):
        raise ValueError(f"{path} is not a cfclient CSV log: its first line does not start with 'Timestamp'")
    header = next(csv.reader([lines[0]]))
    if header[0] != "Timestamp" or len(header) < 2 or len(set(header)) != len(header):
        raise ValueError(f"{path}: the header must be 'Timestamp' and distinct variable names, got {lines[0]!r}")
    rows: list[list[float]] = []
    # cfclient ends every row with a newline: without one the writer stopped inside the last row
    cut = len(lines) > 1 and not text.endswith("\n")
    if cut and not allow_truncated:
        raise ValueError(
            f"{path} is truncated: its last row (line {len(lines)}) is cut short; pass --allow-truncated "
            "(allow_truncated=True) to drop that row"
        )
    for number, line in enumerate(lines[1 : len(lines) - 1 if cut else len(lines)], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        try:
            if len(fields) != len(header):
                raise ValueError(f"{len(fields)} fields, the header has {len(header)}")
            rows.append([float(f) for f in fields])
        except ValueError as exc:
            raise ValueError(f"{path} is damaged at line {number} ({exc})") from None
    truncated = cut
    values = np.array(rows, dtype=float).reshape(len(rows), len(header))
    time = values[:, 0] * 1e-3  # ms -> s
    return {name: _series(time, values[:, k]) for k, name in enumerate(header) if k > 0}, truncated


def write_cfclient_csv(path: str | Path, variables: Sequence[str], time: np.ndarray, values: np.ndarray) -> Path:
    """Write a cfclient CSV log (module docstring): ``time`` (n,) s, ``values`` (n, len(variables)).

    For tests and examples, like :func:`write_usd_log`."""
    values = np.asarray(values).reshape(len(time), len(variables))
    text = io.StringIO()
    text.write(",".join(["Timestamp", *variables]) + "\n")
    for t, row in zip(np.asarray(time, dtype=float), values, strict=True):
        text.write(",".join([str(int(round(t * 1e3))), *(repr(float(v)) for v in row)]) + "\n")
    path = Path(path)
    path.write_text(text.getvalue())
    return path


# ------------------------------------------------------------------ either format
def _series(time: np.ndarray, values: np.ndarray) -> Series:
    """Samples in time order, one per timestamp (the last of equal ones)."""
    order = np.argsort(time, kind="stable")
    time, values = time[order], values[order]
    keep = np.append(time[1:] != time[:-1], True) if len(time) else np.zeros(0, bool)
    return Series(time[keep], values[keep])


def _merge(into: dict[str, Series], variables: Mapping[str, Series]) -> None:
    """Add ``variables``; a name logged twice keeps the series with the most samples."""
    for name, series in variables.items():
        if name not in into or len(series.time) > len(into[name].time):
            into[name] = series


def read_log(path: str | Path, allow_truncated: bool = False) -> CrazyflieLog:
    """Decode a uSD-card log (a file starting with byte 0xBC), a cfclient CSV file, or a folder of
    cfclient CSV files (one flight); the format is told from the content."""
    from ipe_gym.runs import file_sha256

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"log {path} does not exist")
    variables: dict[str, Series] = {}
    if path.is_dir():
        files = sorted(path.glob("*.csv"))
        if not files:
            raise ValueError(f"log folder {path} holds no .csv file (cfclient writes one per log block)")
        digest, truncated = hashlib.sha256(), False
        for file in files:
            found, cut = _read_csv(file, allow_truncated)
            _merge(variables, found)
            truncated |= cut
            digest.update(f"{file.name}:{file_sha256(file)}\n".encode())
        return CrazyflieLog(path, "cfclient-csv", variables, truncated, digest.hexdigest())
    data = path.read_bytes()
    if not data:
        raise ValueError(f"log {path} is empty")
    if data[:1] == bytes([USD_MAGIC]):
        version, events, truncated = decode_usd_log(data, str(path), allow_truncated)
        for event in events.values():
            time = event["timestamp"]
            _merge(variables, {name: _series(time, v) for name, v in event.items() if name != "timestamp"})
        return CrazyflieLog(path, f"usd-v{version}", variables, truncated, hashlib.sha256(data).hexdigest())
    if data.startswith(b"Timestamp"):
        found, truncated = _read_csv(path, allow_truncated)
        return CrazyflieLog(path, "cfclient-csv", found, truncated, hashlib.sha256(data).hexdigest())
    raise ValueError(
        f"{path} is neither a Crazyflie uSD log (first byte 0xBC) nor a cfclient CSV log (first line "
        "starting 'Timestamp')"
    )
