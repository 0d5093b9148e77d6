"""Pressure films: Tekscan F-Scan ASCII exports (.asf) and a plain NPZ grid for other vendors.

Tekscan ASCII layout: ``KEY value`` header lines (ROWS, COLS, ROW_SPACING ``5.08 mm``,
COL_SPACING, SECONDS_PER_FRAME, UNITS ``KPa``, START_FRAME, END_FRAME, ...), then
``ASCII_DATA @@``, then per frame a ``Frame N`` line and ROWS lines of COLS comma-separated
values, ``B`` marking cells outside the insole; ``@@`` closes the data.

NPZ layout (one file per film): ``values`` (n_frames, rows, cols) in Pa, ``pitch`` (2,) m,
``rate`` Hz; optional ``mask`` (rows, cols) bool, ``side`` str, ``start_time`` s.
"""
from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from .. import units
from ..errors import InputError, PressureFileError
from ..trial import PressureFrames

__all__ = ["read_pressure", "read_asf", "write_asf", "read_npz", "write_npz"]

_QTY = re.compile(r"^\s*([-+0-9.eE]+)\s*([A-Za-z0-9/²]*)")


def read_pressure(path: str | os.PathLike, *, side: str = "") -> PressureFrames:
    """Read a pressure film, choosing the format by extension (.asf or .npz).

    Parameters
    ----------
    path : path-like
    side : {"left", "right", ""}
        Which foot the film is under (a session file says; an NPZ may store it).
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".asf":
        return read_asf(path, side=side)
    if ext == ".npz":
        return read_npz(path, side=side)
    raise PressureFileError(f"unknown pressure format {ext!r}: expected .asf (Tekscan ASCII) or "
                            ".npz (gaitlab grid)", file=str(path))


def _quantity(text: str, expect: str, path: Path, key: str) -> float:
    m = _QTY.match(text)
    if not m:
        raise PressureFileError(f"{key} {text!r} is not a number with a unit", file=str(path))
    value, unit = float(m.group(1)), m.group(2)
    try:
        return value * (units.factor(unit, expect) if unit else 1.0)
    except (KeyError, ValueError) as exc:
        raise PressureFileError(f"{key}: {exc}", file=str(path)) from None


def read_asf(path: str | os.PathLike, *, side: str = "") -> PressureFrames:
    """Read a Tekscan ASCII export (.asf) into :class:`~gaitlab.trial.PressureFrames`.

    Pressures are converted from the file's UNITS to Pa; the pitch comes from ROW_SPACING and
    COL_SPACING, the rate from SECONDS_PER_FRAME; cells marked ``B`` in the first frame are
    outside the sensor (``mask`` False, value 0).

    Raises
    ------
    PressureFileError
        A missing header key, a frame of the wrong size, a value that is not a number, or
        frame numbers out of sequence; the message names the file and the frame.
    """
    path = Path(path)
    if not path.exists():
        raise InputError("no such file", file=str(path))
    text = path.read_text(errors="replace")
    head, sep, body = text.partition("ASCII_DATA")
    if not sep:
        raise PressureFileError("no ASCII_DATA section: not a Tekscan ASCII export", file=str(path))
    header: dict[str, str] = {}
    for line in head.splitlines():
        parts = line.strip().split(None, 1)
        if parts and parts[0].isupper():
            header[parts[0]] = parts[1].strip() if len(parts) > 1 else ""
    for key in ("ROWS", "COLS", "ROW_SPACING", "COL_SPACING", "SECONDS_PER_FRAME"):
        if key not in header:
            raise PressureFileError(f"header has no {key}", file=str(path))
    rows, cols = int(header["ROWS"]), int(header["COLS"])
    pitch = (_quantity(header["ROW_SPACING"], "length", path, "ROW_SPACING"),
             _quantity(header["COL_SPACING"], "length", path, "COL_SPACING"))
    spf = float(header["SECONDS_PER_FRAME"])
    if spf <= 0:
        raise PressureFileError(f"SECONDS_PER_FRAME is {spf}", file=str(path))
    unit = header.get("UNITS", "kPa")
    try:
        scale = units.factor(unit, "pressure")
    except (KeyError, ValueError) as exc:
        raise PressureFileError(f"UNITS: {exc}", file=str(path)) from None

    body = body.split("@@", 2)
    data = body[1] if len(body) >= 2 else body[0]
    # Regular layout: "Frame", N, then `rows` comma-joined rows (no spaces inside a row).
    toks = data.split()
    step = rows + 2
    n_frames = len(toks) // step
    numbers = [int(t) if t.isdigit() else -1 for t in toks[1::step]]
    if not toks or toks[0] != "Frame":
        raise PressureFileError("no frames after ASCII_DATA", file=str(path))
    regular = (len(toks) == n_frames * step and toks[0::step].count("Frame") == n_frames
               and "Frame" not in (t for k in range(n_frames) for t in toks[k * step + 2:(k + 1) * step]))
    if not regular:
        numbers = [int(n) for n in _FRAME.findall(data)]
        _locate_bad_frame(data, numbers, rows, cols, path)
    if numbers != list(range(numbers[0], numbers[0] + n_frames)):
        bad = next(n for i, n in enumerate(numbers) if n != numbers[0] + i)
        raise PressureFileError(f"frame numbers out of sequence at Frame {bad}", file=str(path))
    lines = [t for k in range(n_frames) for t in toks[k * step + 2:(k + 1) * step]]
    if any(ln.count(",") != cols - 1 for ln in lines):
        _locate_bad_frame(data, numbers, rows, cols, path)
    # 'B' (outside the sensor) parses as NaN, which marks it; the file holds no NaN of its own
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)   # fromstring warns on bad tokens
        try:
            values = np.fromstring(",".join(lines).replace("B", "nan"), dtype=np.float32, sep=",")
        except DeprecationWarning:
            values = np.zeros(0, np.float32)
    if values.size != n_frames * rows * cols:
        _locate_bad_value(lines, numbers, rows, path)
    values = values.reshape(n_frames, rows, cols)
    outside = np.isnan(values)
    values[outside] = 0.0
    mask = ~outside[0]
    values *= np.float32(scale)
    first = int(header.get("START_FRAME", numbers[0]) or numbers[0])
    return PressureFrames(values=values, pitch=np.array(pitch), rate=1.0 / spf, side=side,
                          mask=mask, start_time=(first - 1) * spf, source=str(path))


_FRAME = re.compile(r"^\s*Frame\s+(\d+)\s*$", re.M)


def _locate_bad_frame(data: str, numbers: list[int], rows: int, cols: int, path: Path):
    """Slow path, only for a malformed file: name the first frame of the wrong size."""
    chunks = _FRAME.split(data)[2::2]
    for num, chunk in zip(numbers, chunks):
        lines = [ln for ln in chunk.split() if ln]
        if len(lines) != rows or any(ln.count(",") != cols - 1 for ln in lines):
            raise PressureFileError(f"Frame {num} is not {rows} rows of {cols} values", file=str(path))
    raise PressureFileError(f"the data are not {len(numbers)} frames of {rows} × {cols}", file=str(path))


def _locate_bad_value(lines: list[str], numbers: list[int], rows: int, path: Path):
    for i, ln in enumerate(lines):
        for tok in ln.split(","):
            if tok.strip() != "B" and not _is_number(tok):
                raise PressureFileError(f"Frame {numbers[i // rows]}: value {tok!r} is not a number",
                                        file=str(path))
    raise PressureFileError("unreadable values in the data section", file=str(path))


def _is_number(t: str) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return False


def write_asf(frames: PressureFrames, path: str | os.PathLike, *, unit: str = "KPa",
              comment: str = "") -> Path:
    """Write a film as a Tekscan ASCII export that :func:`read_asf` (and Tekscan tools) read.

    Values are written with 4 decimals in ``unit``; cells outside ``mask`` as ``B``.
    """
    path = Path(path)
    n, rows, cols = frames.values.shape
    v = frames.values / np.float32(units.factor(unit, "pressure"))
    spf = 1.0 / frames.rate
    first = int(round(frames.start_time / spf)) + 1
    lines = ["DATA_TYPE MOVIE", "VERSION gaitlab", "SENSOR_TYPE FSCAN", f"ROWS {rows}", f"COLS {cols}",
             f"ROW_SPACING {frames.pitch[0] * 1e3:.4f} mm", f"COL_SPACING {frames.pitch[1] * 1e3:.4f} mm",
             f"SENSEL_AREA {frames.sensel_area * 1e6:.4f} mm2", f"SECONDS_PER_FRAME {spf:.9g}",
             "COMMENTS:", comment, f"START_FRAME {first}", f"END_FRAME {first + n - 1}",
             f"UNITS {unit}", "ASCII_DATA @@", ""]
    flat = v.reshape(n, rows * cols)
    # the values' text built as one fixed-width byte array, cell by cell (most sensels are
    # unloaded: "0"), then the padding dropped: each row ends in a newline, each frame in a
    # blank line, and each frame starts with its "Frame N" line (the first column)
    nz = flat != 0
    loaded = _fixed4(flat[nz])
    cells = np.full(flat.shape, b"0", dtype=loaded.dtype if loaded.size else "S1")
    cells[nz] = loaded
    cells[:, ~frames.mask.reshape(-1)] = b"B"
    seps = np.where((np.arange(rows * cols) + 1) % cols == 0, b"\n", b",").astype("S2")
    seps[-1] = b"\n\n"
    cells = np.strings.add(cells, seps[None, :])
    heads = np.array([b"Frame %d\n" % k for k in range(first, first + n)], dtype="S")
    width = max(cells.dtype.itemsize, heads.dtype.itemsize)
    data = np.concatenate([heads[:, None].astype(f"S{width}"), cells.astype(f"S{width}")], axis=1)
    data = data.tobytes().translate(None, b"\0")
    _atomic_write(path, ("\n".join(lines) + "\n").encode() + data + b"@@\n")
    return path


def read_npz(path: str | os.PathLike, *, side: str = "") -> PressureFrames:
    """Read a gaitlab NPZ pressure grid (see the module docstring for its keys)."""
    path = Path(path)
    if not path.exists():
        raise InputError("no such file", file=str(path))
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ("values", "pitch", "rate") if k not in z]
            if missing:
                raise PressureFileError(f"NPZ grid lacks {', '.join(missing)}", file=str(path))
            stored_side = str(z["side"]) if "side" in z else ""
            return PressureFrames(values=z["values"], pitch=z["pitch"], rate=float(z["rate"]),
                                  side=side or stored_side, mask=z["mask"] if "mask" in z else None,
                                  start_time=float(z["start_time"]) if "start_time" in z else 0.0,
                                  source=str(path))
    except (ValueError, OSError) as exc:
        raise PressureFileError(f"not a readable NPZ grid ({exc})", file=str(path)) from None


def write_npz(frames: PressureFrames, path: str | os.PathLike) -> Path:
    """Write a film as a gaitlab NPZ grid."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}.npz")
    np.savez_compressed(tmp, values=frames.values, pitch=frames.pitch, rate=frames.rate,
                        mask=frames.mask, side=frames.side, start_time=frames.start_time)
    os.replace(tmp, path)
    return path


def _fixed4(x: np.ndarray) -> np.ndarray:
    """``"%.4f" % x`` of each float32 of ``x`` (1-D), as bytes, without a Python call per
    value. Exact: a float32 times 10⁴ is exact in float64, so rounding that to an integer
    (half to even, as printf does) rounds the value itself."""
    q = np.rint(np.abs(x.astype(np.float64)) * 1e4).astype(np.int64)
    whole, frac = np.divmod(q, 10000)
    top = int(whole.max(initial=0))
    if top < 1_000_000:                       # a table of the integer parts (kPa: a few hundred)
        ints = np.array([b"%d" % i for i in range(top + 1)], dtype="S")[whole]
    else:
        uniq, inv = np.unique(whole, return_inverse=True)
        ints = np.array([b"%d" % i for i in uniq.tolist()], dtype="S")[inv]
    out = np.strings.add(ints, np.array([b".%04d" % i for i in range(10000)], dtype="S5")[frac])
    neg = np.signbit(x)
    return np.where(neg, np.strings.add(b"-", out), out) if neg.any() else out


def _atomic_write(path: Path, content: str | bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    if isinstance(content, bytes):
        tmp.write_bytes(content)
    else:
        tmp.write_text(content)
    os.replace(tmp, path)


def inspect_pressure(path: str | os.PathLike) -> dict:
    """What a pressure file holds, as a JSON-ready dict; never raises for a bad file."""
    path = Path(path)
    try:
        f = read_pressure(path)
    except InputError as exc:
        return {"file": str(path), "problems": [{"code": "unreadable", "severity": "error",
                                                 "message": exc.message}]}
    total = f.total_force()
    problems = []
    sat = float(f.values.max(initial=0.0))
    if not np.any(f.values > 0):
        problems.append({"code": "film_empty", "severity": "warning",
                         "message": "no sensel is ever loaded"})
    regions = []
    if np.any(f.values > 0):
        from ..pressure import condition, film_coordinates, frame_region_table
        v = condition(f.values, f.mask, rate=f.rate, cutoff_hz=None)      # spatial smoothing, noise floor
        regions = frame_region_table(v, film_coordinates(f.shape, f.pitch), area=float(np.prod(f.pitch)),
                                     side=f.side)
    return {"file": str(path), "format": path.suffix.lower().lstrip("."), "regions": regions,
            "frames": f.n_frames, "rows": f.shape[0], "cols": f.shape[1],
            "pitch_m": [float(x) for x in f.pitch], "rate": f.rate, "duration": f.n_frames / f.rate,
            "sensels_inside": int(f.mask.sum()), "peak_pressure_pa": sat,
            "peak_total_force_n": float(total.max(initial=0.0)),
            "frames_loaded": int((total > 0).sum()), "side": f.side, "problems": problems}
