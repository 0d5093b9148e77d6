"""The data types of one trial: frozen dataclasses over read-only numpy arrays, in SI units and
in the lab frame (+x walking direction, +y left, +z up).

Stages never modify these objects; they build new ones with :func:`dataclasses.replace`.
Time is the first axis of every array and xyz the last.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .errors import Problem
from .frames import Transform

__all__ = ["Markers", "Analogs", "ForcePlate", "PressureFrames", "Events", "Subject",
           "ModelOutput", "Trial"]


def _ro(a, dtype=float) -> np.ndarray:
    """A read-only copy of ``a`` (views of caller data are never kept)."""
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


def _set(obj, name, value):
    object.__setattr__(obj, name, value)


@dataclass(frozen=True, eq=False)
class Markers:
    """Marker trajectories.

    Attributes
    ----------
    labels : tuple of str
        Marker names, unique, without subject prefix.
    positions : ndarray, shape (n_frames, n_markers, 3), float64, m, lab frame
        NaN where the marker was not seen.
    rate : float
        Sampling rate in Hz.
    first_frame : int
        Capture frame number (1-based, as in C3D) of the first sample; sample ``i`` is at time
        ``(first_frame - 1 + i) / rate`` s on the capture clock that events use.
    """

    labels: tuple[str, ...]
    positions: np.ndarray
    rate: float
    first_frame: int = 1

    def __post_init__(self):
        _set(self, "labels", tuple(str(s) for s in self.labels))
        p = _ro(self.positions)
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != len(self.labels):
            raise ValueError(f"positions must have shape (n_frames, {len(self.labels)}, 3), got {p.shape}")
        if len(set(self.labels)) != len(self.labels):
            raise ValueError("marker labels must be unique")
        _set(self, "positions", p)
        _set(self, "rate", float(self.rate))
        _set(self, "first_frame", int(self.first_frame))

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def time(self) -> np.ndarray:
        """Sample times in s on the capture clock, shape (n_frames,)."""
        return (self.first_frame - 1 + np.arange(self.n_frames)) / self.rate

    def __contains__(self, label: str) -> bool:
        return label in self.labels

    def __getitem__(self, label: str) -> np.ndarray:
        """Trajectory of one marker, shape (n_frames, 3), m."""
        try:
            return self.positions[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"no marker {label!r}") from None

    def select(self, labels) -> "Markers":
        """A new Markers holding only ``labels``, in that order."""
        idx = [self.labels.index(s) for s in labels]
        return Markers(tuple(labels), self.positions[:, idx], self.rate, self.first_frame)


@dataclass(frozen=True, eq=False)
class Analogs:
    """Analog channels.

    Attributes
    ----------
    labels : tuple of str
    values : ndarray, shape (n_samples, n_channels), float64
        Channel values as stored, after the file's OFFSET, SCALE and GEN_SCALE: these are the
        signals (often volts or amplifier units); force plates are computed from them and
        converted to SI on reading, so the SI rule holds for every derived quantity.
    units : tuple of str
        Unit of each channel as the file declares it (``"N"``, ``"Nmm"``, ``"V"``...).
    rate : float
        Sampling rate in Hz.
    first_sample_time : float
        Time in s of the first sample, on the same clock as :attr:`Markers.time`.
    """

    labels: tuple[str, ...]
    values: np.ndarray
    units: tuple[str, ...]
    rate: float
    first_sample_time: float = 0.0

    def __post_init__(self):
        _set(self, "labels", tuple(str(s) for s in self.labels))
        _set(self, "units", tuple(str(s) for s in self.units))
        v = _ro(self.values)
        if v.ndim != 2 or v.shape[1] != len(self.labels) or len(self.units) != len(self.labels):
            raise ValueError(f"values must have shape (n_samples, {len(self.labels)}) with one unit each")
        _set(self, "values", v)
        _set(self, "rate", float(self.rate))

    @property
    def n_samples(self) -> int:
        return self.values.shape[0]

    @property
    def time(self) -> np.ndarray:
        return self.first_sample_time + np.arange(self.n_samples) / self.rate

    def __getitem__(self, label: str) -> np.ndarray:
        try:
            return self.values[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"no analog channel {label!r}") from None


@dataclass(frozen=True, eq=False)
class ForcePlate:
    """One force plate's wrench, computed by gaitlab from its analog channels.

    Attributes
    ----------
    corners : ndarray, shape (4, 3), m, lab frame
        Surface corners in the C3D order (quadrants +x+y, −x+y, −x−y, +x−y of the plate frame).
    force : ndarray, shape (n, 3), N, lab frame
        Force acting ON the body (vertical component > 0 when standing); zero where unloaded.
    moment : ndarray, shape (n, 3), N·m, lab frame
        Free moment about the COP (along the plate normal); zero where unloaded.
    cop : ndarray, shape (n, 3), m, lab frame
        Centre of pressure on the plate surface; NaN where the vertical force is below
        ``threshold``.
    rate : float
        Sampling rate in Hz (the analog rate).
    plate_type : int
        C3D FORCE_PLATFORM:TYPE (1–4).
    index : int
        0-based index of the plate in FORCE_PLATFORM.
    channels : tuple of int
        0-based analog channel indices used (6 or 8).
    origin : ndarray, shape (3,), m, plate frame
        Transducer-to-surface-centre vector as used (after any sign fix); for type 3,
        (a, b, az0).
    cal_matrix : ndarray, shape (6, 6) or None
        Type 4 calibration matrix (channel values → [F; M]), as stored.
    zero : tuple of int
        FORCE_PLATFORM:ZERO baseline frame range (1-based; (0, 0) = none).
    threshold : float
        Vertical force in N below which the COP is undefined.
    first_sample_time : float
        Time in s of the first sample.
    length_unit : str
        Length unit the stored channels use for moments (N·unit) and type-1 COP: the C3D
        convention is the file's point unit. The writer rescales channels when it changes it.
    """

    corners: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    cop: np.ndarray
    rate: float
    plate_type: int = 2
    index: int = 0
    channels: tuple[int, ...] = ()
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    cal_matrix: np.ndarray | None = None
    zero: tuple[int, int] = (0, 0)
    threshold: float = 20.0
    first_sample_time: float = 0.0
    length_unit: str = "mm"

    def __post_init__(self):
        for name in ("force", "moment", "cop"):
            a = _ro(getattr(self, name))
            if a.ndim != 2 or a.shape[1] != 3:
                raise ValueError(f"{name} must have shape (n, 3), got {a.shape}")
            _set(self, name, a)
        if not (self.force.shape == self.moment.shape == self.cop.shape):
            raise ValueError("force, moment and cop must have the same shape")
        c = _ro(self.corners)
        if c.shape != (4, 3):
            raise ValueError(f"corners must have shape (4, 3), got {c.shape}")
        _set(self, "corners", c)
        _set(self, "origin", _ro(self.origin))
        if self.cal_matrix is not None:
            _set(self, "cal_matrix", _ro(self.cal_matrix))
        _set(self, "channels", tuple(int(i) for i in self.channels))
        _set(self, "zero", tuple(int(i) for i in self.zero))
        _set(self, "rate", float(self.rate))

    @property
    def name(self) -> str:
        return f"plate{self.index + 1}"

    @property
    def n_samples(self) -> int:
        return self.force.shape[0]

    @property
    def time(self) -> np.ndarray:
        return self.first_sample_time + np.arange(self.n_samples) / self.rate

    @property
    def centre(self) -> np.ndarray:
        """Surface centre, shape (3,), m, lab frame."""
        return self.corners.mean(axis=0)

    @property
    def loaded(self) -> np.ndarray:
        """Boolean (n,): vertical force at or above the threshold."""
        return ~np.isnan(self.cop[:, 0])


@dataclass(frozen=True, eq=False)
class PressureFrames:
    """An in-shoe (or floor) pressure film recording.

    Attributes
    ----------
    values : ndarray, shape (n_frames, rows, cols), float32, Pa
        Pressure per sensel; 0 outside the sensor (see ``mask``).
    pitch : ndarray, shape (2,), m
        Sensel spacing along rows and columns.
    rate : float
        Frame rate in Hz.
    side : str
        ``"left"``, ``"right"`` or ``""`` when unknown.
    mask : ndarray, shape (rows, cols), bool
        True where a sensel exists (False for cells outside the insole, 'B' in Tekscan files).
    start_time : float
        Time in s of the first frame on the film's own clock (its lag to the plates is found
        later, by the pressure stage).
    source : str
        File it was read from.
    """

    values: np.ndarray
    pitch: np.ndarray
    rate: float
    side: str = ""
    mask: np.ndarray | None = None
    start_time: float = 0.0
    source: str = ""

    def __post_init__(self):
        v = _ro(self.values, dtype=np.float32)
        if v.ndim != 3:
            raise ValueError(f"values must have shape (n_frames, rows, cols), got {v.shape}")
        _set(self, "values", v)
        _set(self, "pitch", _ro(np.broadcast_to(np.asarray(self.pitch, dtype=float), (2,))))
        m = np.ones(v.shape[1:], bool) if self.mask is None else np.asarray(self.mask, bool)
        if m.shape != v.shape[1:]:
            raise ValueError(f"mask must have shape {v.shape[1:]}, got {m.shape}")
        _set(self, "mask", _ro(m, dtype=bool))
        if self.side not in ("left", "right", ""):
            raise ValueError(f"side must be 'left', 'right' or '', got {self.side!r}")
        _set(self, "rate", float(self.rate))

    @property
    def n_frames(self) -> int:
        return self.values.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape[1:]

    @property
    def sensel_area(self) -> float:
        """Area of one sensel in m²."""
        return float(self.pitch[0] * self.pitch[1])

    @property
    def time(self) -> np.ndarray:
        return self.start_time + np.arange(self.n_frames) / self.rate

    def total_force(self) -> np.ndarray:
        """Summed normal force per frame, shape (n_frames,), N."""
        return self.values.sum(axis=(1, 2), dtype=np.float64) * self.sensel_area


#: Normalised event kinds.
EVENT_KINDS = ("foot_strike", "foot_off", "general")


@dataclass(frozen=True, eq=False)
class Events:
    """Gait events, one entry per event, sorted by time.

    Attributes
    ----------
    times : ndarray, shape (n,), s
        On the capture clock (as :attr:`Markers.time`).
    kinds : tuple of str
        ``"foot_strike"``, ``"foot_off"`` or ``"general"``.
    sides : tuple of str
        ``"left"``, ``"right"`` or ``""``.
    labels : tuple of str
        Label as written in the file.
    """

    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    kinds: tuple[str, ...] = ()
    sides: tuple[str, ...] = ()
    labels: tuple[str, ...] = ()

    def __post_init__(self):
        t = np.asarray(self.times, float).reshape(-1)
        n = t.size
        kinds, sides = tuple(self.kinds), tuple(self.sides)
        labels = tuple(self.labels) if self.labels else kinds
        if not (len(kinds) == len(sides) == len(labels) == n):
            raise ValueError("times, kinds, sides and labels must have the same length")
        bad = set(kinds) - set(EVENT_KINDS)
        if bad:
            raise ValueError(f"unknown event kinds {sorted(bad)}; use {EVENT_KINDS}")
        order = np.argsort(t, kind="stable")
        _set(self, "times", _ro(t[order]))
        _set(self, "kinds", tuple(kinds[i] for i in order))
        _set(self, "sides", tuple(sides[i] for i in order))
        _set(self, "labels", tuple(labels[i] for i in order))

    def __len__(self) -> int:
        return self.times.size

    def of(self, kind: str, side: str | None = None) -> np.ndarray:
        """Times (s) of the events of ``kind`` (and ``side`` when given)."""
        sel = [i for i, (k, s) in enumerate(zip(self.kinds, self.sides))
               if k == kind and (side is None or s == side)]
        return self.times[sel]


@dataclass(frozen=True)
class Subject:
    """Subject data.

    Attributes
    ----------
    id : str
    mass : float or None
        Body mass in kg.
    height : float or None
        Standing height in m.
    sex : str
        ``"female"``, ``"male"`` or ``""``.
    leg_length : dict
        ``{"left": m, "right": m}`` where known.
    mass_estimated : bool
        True when ``mass`` was estimated from the plates rather than given.
    """

    id: str = ""
    mass: float | None = None
    height: float | None = None
    sex: str = ""
    leg_length: Mapping[str, float] = field(default_factory=dict)
    mass_estimated: bool = False

    def __post_init__(self):
        _set(self, "leg_length", MappingProxyType(dict(self.leg_length)))


@dataclass(frozen=True, eq=False)
class ModelOutput:
    """A model output stored in a C3D as a point (angles, moments, powers...), kept as stored.

    Attributes
    ----------
    values : ndarray, shape (n_frames, 3)
        In the file's own unit and frame; NaN where invalid.
    unit : str
        The unit the file declares (e.g. ``"deg"``, ``"Nmm"``; Plug-in Gait writes per-kg
        moments under ``"Nmm"``).
    kind : str
        C3D type group: ``"angle"``, ``"force"``, ``"moment"``, ``"power"``, ``"scalar"``...
    """

    values: np.ndarray
    unit: str
    kind: str

    def __post_init__(self):
        _set(self, "values", _ro(self.values))


def _ro_mapping(m) -> Mapping:
    return MappingProxyType(dict(m or {}))


@dataclass(frozen=True, eq=False)
class Trial:
    """Everything read for one trial.

    Attributes
    ----------
    markers : Markers
    analogs : Analogs or None
    force_plates : tuple of ForcePlate
    pressure : mapping side → PressureFrames
    events : Events
    subject : Subject
    source : str
        Path of the file read.
    name : str
        Trial name (from session.toml, else the file stem).
    lab_from_capture : Transform
        Rotation applied once, on reading, from the capture system's axes to the lab frame.
    extras : mapping label → ModelOutput
        Model outputs stored as points, untouched by unit scaling.
    problems : tuple of Problem
        What the reader found and fixed or assumed (see ``gaitlab inspect``).
    kind : str
        ``static``, ``functional``, ``calibration``, ``walk``, ``perturbation``, ``slip``...
    """

    markers: Markers
    analogs: Analogs | None = None
    force_plates: tuple[ForcePlate, ...] = ()
    pressure: Mapping[str, PressureFrames] = field(default_factory=dict)
    events: Events = field(default_factory=Events)
    subject: Subject = field(default_factory=Subject)
    source: str = ""
    name: str = ""
    lab_from_capture: Transform = field(
        default_factory=lambda: Transform.identity(target="lab", source="capture"))
    extras: Mapping[str, ModelOutput] = field(default_factory=dict)
    problems: tuple[Problem, ...] = ()
    kind: str = "walk"

    def __post_init__(self):
        _set(self, "force_plates", tuple(self.force_plates))
        _set(self, "pressure", _ro_mapping(self.pressure))
        _set(self, "extras", _ro_mapping(self.extras))
        _set(self, "problems", tuple(self.problems))

    @property
    def duration(self) -> float:
        """Duration in s of the marker data (n_frames / rate)."""
        return self.markers.n_frames / self.markers.rate
