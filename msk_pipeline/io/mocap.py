"""Motion-capture files: markers (OpenSim ``.trc``, ``.c3d``) and joint coordinates (OpenSim ``.mot``/``.sto``).

Every reader returns SI arrays: marker positions in metres (NaN where a marker is missing in a
frame), times in seconds, coordinates in radians (translations, ``*_tx/_ty/_tz``, in metres).
Units come from the file's header and are checked; a bad file raises :class:`InputError`
naming the file, the field (or marker and frame) and what was expected.

:func:`landmarks_from_trial` is the step from a trial to the ISB landmarks of
:mod:`msk_pipeline.core.isb`: it checks the markers of a marker map, fills the short gaps
(reported) and refuses the long ones, naming the file, the marker and the frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from msk_pipeline.config.run import CoordinateNames
from msk_pipeline.core import isb
from msk_pipeline.core.recorded import RecordedMotion
from msk_pipeline.core.signal import GapTooLongError, fill_gaps, lowpass_zero_lag, movement_phases, resample
from msk_pipeline.errors import InputError, MskError
from msk_pipeline.io.sto import read_sto

#: length units of marker files -> metres
LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@dataclass(frozen=True)
class MarkerTrial:
    """Marker trajectories of one trial, SI units.

    ``markers[name]``: (F, 3) positions in metres in the file's (laboratory) frame, NaN where
    missing.  ``analogs[name]``: (N,) samples at ``analog_rate_hz`` (in the file's units,
    ``None`` rate when the file has no analogs).
    """

    source: str
    time_s: np.ndarray
    rate_hz: float
    markers: dict[str, np.ndarray]
    analogs: dict[str, np.ndarray] = field(default_factory=dict)
    analog_rate_hz: float | None = None

    @property
    def n_frames(self) -> int:
        return len(self.time_s)


@dataclass(frozen=True)
class CoordinateTrial:
    """Joint coordinates of one trial (OpenSim ``.mot``/``.sto``): radians, translations in metres."""

    source: str
    time_s: np.ndarray
    coordinates: dict[str, np.ndarray]


def _length_scale(unit: str, path: Path, field_name: str) -> float:
    scale = LENGTH_UNITS.get(unit.strip().lower())
    if scale is None:
        raise InputError(f"unknown length unit {unit.strip()!r}, expected one of {sorted(LENGTH_UNITS)}",
                         file=str(path), field=field_name)
    return scale


def _read_lines(path: Path, what: str) -> list[str]:
    try:
        return path.read_text(encoding="utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        raise InputError(f"file not found, expected {what}", file=str(path)) from None


def _number(text: str) -> float:
    text = text.strip()
    return float(text) if text else float("nan")


def read_trc(path: str | Path) -> MarkerTrial:
    """Read an OpenSim TRC marker file (header ``DataRate ... Units``; empty or NaN cells = missing)."""
    path = Path(path)
    lines = _read_lines(path, "a TRC marker file")
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise InputError("is not a TRC file (the first line should start with PathFileType)", file=str(path))
    keys = lines[1].split("\t")
    values = lines[2].split("\t")
    header = {k.strip(): v.strip() for k, v in zip(keys, values, strict=False) if k.strip()}
    for key in ("DataRate", "Units"):
        if key not in header:
            raise InputError(f"header has no {key!r} (have {sorted(header)})", file=str(path), field=key)
    scale = _length_scale(header["Units"], path, "Units")
    try:
        rate = float(header["DataRate"])
    except ValueError:
        raise InputError(f"DataRate {header['DataRate']!r} is not a number", file=str(path),
                         field="DataRate") from None
    if not rate > 0:
        raise InputError(f"DataRate {rate} must be positive", file=str(path), field="DataRate")
    names = [n.strip() for n in lines[3].split("\t")[2:] if n.strip()]
    if len(set(names)) != len(names):
        raise InputError("marker names repeat on line 4", file=str(path), field="markers")
    ncol = 2 + 3 * len(names)
    rows = []
    for lineno, ln in enumerate(lines[5:], start=6):
        if not ln.strip():
            continue
        cells = ln.split("\t")
        if len(cells) < ncol:          # trailing empty cells are often dropped: pad them as missing
            cells = cells + [""] * (ncol - len(cells))
        try:
            rows.append([_number(c) for c in cells[:ncol]])
        except ValueError:
            frame = cells[0].strip() or "?"
            raise InputError(f"line {lineno} (frame {frame}) holds a value that is not a number",
                             file=str(path), field=f"line {lineno}") from None
    if not rows:
        raise InputError("no data rows after the header", file=str(path))
    data = np.array(rows, dtype=float)
    time_s = data[:, 1]
    if not np.all(np.isfinite(time_s)) or np.any(np.diff(time_s) <= 0):
        bad = int(np.flatnonzero(~np.isfinite(time_s) | np.r_[False, np.diff(time_s) <= 0])[0])
        raise InputError(f"times must be finite and increasing; frame {bad} breaks it", file=str(path),
                         field="Time")
    markers = {n: data[:, 2 + 3 * i: 5 + 3 * i] * scale for i, n in enumerate(names)}
    return MarkerTrial(source=str(path), time_s=time_s, rate_hz=rate, markers=markers)


def read_c3d(path: str | Path) -> MarkerTrial:
    """Read a C3D file through ezc3d (the ``mocap`` extra): markers by ``POINT:LABELS``, units from
    ``POINT:UNITS``, analogs by ``ANALOG:LABELS`` at ``ANALOG:RATE``.  Times start at the file's
    first frame / rate.  Invalid points (negative residual) are NaN."""
    path = Path(path)
    try:
        import ezc3d
    except ImportError:
        raise MskError("reading C3D files needs ezc3d: pip install 'msk-pipeline[mocap]'", file=str(path)) from None
    if not path.is_file():
        raise InputError("file not found, expected a C3D file", file=str(path))
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as exc:    # ezc3d raises plain RuntimeError/IOError for unreadable files
        raise InputError(f"not a readable C3D file ({exc})", file=str(path)) from None
    params = c3d["parameters"]
    point = params["POINT"]
    units = point.get("UNITS", {}).get("value", [])
    if not len(units):
        raise InputError("no POINT:UNITS parameter, expected mm, cm or m", file=str(path), field="POINT:UNITS")
    scale = _length_scale(str(units[0]), path, "POINT:UNITS")
    labels = [str(s).strip() for s in point["LABELS"]["value"]]
    rate = float(c3d["header"]["points"]["frame_rate"])
    first = int(c3d["header"]["points"]["first_frame"])
    pts = np.asarray(c3d["data"]["points"], dtype=float)        # (4, n_markers, F)
    residual = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)  # (1, n_markers, F)
    xyz = pts[:3] * scale
    xyz[:, residual[0] < 0] = np.nan
    markers = {name: np.ascontiguousarray(xyz[:, i].T) for i, name in enumerate(labels)}
    analogs: dict[str, np.ndarray] = {}
    analog_rate = None
    an = np.asarray(c3d["data"]["analogs"], dtype=float)     # (1, n_channels, N)
    if an.size:
        analog_rate = float(params["ANALOG"]["RATE"]["value"][0])
        names = [str(s).strip() for s in params["ANALOG"]["LABELS"]["value"]]
        analogs = {name: an[0, i].copy() for i, name in enumerate(names)}
    n = xyz.shape[2]
    return MarkerTrial(source=str(path), time_s=(first + np.arange(n)) / rate, rate_hz=rate, markers=markers,
                       analogs=analogs, analog_rate_hz=analog_rate)


def read_markers(path: str | Path) -> MarkerTrial:
    """A marker trial from a ``.trc`` or ``.c3d`` file (by suffix)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".trc":
        return read_trc(path)
    if suffix == ".c3d":
        return read_c3d(path)
    raise InputError(f"unknown marker file type {suffix!r}, expected .trc or .c3d", file=str(path))


def _is_translation(name: str) -> bool:
    return name.endswith(("_tx", "_ty", "_tz"))


def read_mot(path: str | Path) -> CoordinateTrial:
    """Joint coordinates from an OpenSim ``.mot``/``.sto`` file; the header's ``inDegrees`` (yes/no) is
    required.  Rotational coordinates are returned in radians; translations (OpenSim's ``*_tx``,
    ``*_ty``, ``*_tz`` names) as they are (metres)."""
    path = Path(path)
    table = read_sto(path)
    flag = table.header.get("inDegrees")
    if flag is None or flag.strip().lower() not in ("yes", "no"):
        raise InputError(f"header inDegrees is {flag!r}, expected 'yes' or 'no'", file=str(path), field="inDegrees")
    time_s = table.data["time"].to_numpy(dtype=float)
    if len(time_s) == 0 or np.any(np.diff(time_s) <= 0):
        raise InputError("times must be increasing", file=str(path), field="time")
    to_rad = np.pi / 180.0 if table.in_degrees else 1.0
    coords = {c: table.data[c].to_numpy(dtype=float) * (1.0 if _is_translation(c) else to_rad)
              for c in table.data.columns if c != "time"}
    return CoordinateTrial(source=str(path), time_s=time_s, coordinates=coords)


@dataclass(frozen=True)
class Landmarks:
    """ISB landmarks derived from a trial's markers, with the gaps that were filled."""

    positions: dict[str, np.ndarray]                   # ISB name -> (F, 3) m
    filled: list[tuple[str, int, int]]                 # (marker, first_frame, last_frame)


def landmarks_from_trial(trial: MarkerTrial, marker_map: dict, *, max_gap_frames: int = 10,
                         cutoff_hz: float | None = None) -> Landmarks:
    """ISB landmarks of ``marker_map`` (see :func:`msk_pipeline.core.isb.derive_landmarks`) from a trial.

    The markers the map uses must exist; runs of missing frames no longer than ``max_gap_frames``
    are filled by cubic-spline interpolation and reported; a longer run, or one touching the
    first or last frame, raises :class:`InputError` naming the file, the marker and the frames.
    ``cutoff_hz``: the markers are low-passed (:func:`~msk_pipeline.core.signal.lowpass_zero_lag`)
    after filling and before the landmarks are derived.
    """
    used = isb.markers_used(marker_map)
    missing = [m for m in used if m not in trial.markers]
    if missing:
        raise InputError(f"marker {missing[0]!r} of the marker map is not in the file "
                         f"(frames 0-{trial.n_frames - 1}); the file has {sorted(trial.markers)}",
                         file=trial.source, field=f"marker {missing[0]}")
    try:
        filled_markers, filled = fill_gaps({m: trial.markers[m] for m in used}, max_gap_frames)
    except GapTooLongError as gap:
        raise InputError(f"{gap.reason} (frames {gap.first_frame}-{gap.last_frame}, "
                         f"t = {trial.time_s[gap.first_frame]:.3f} s); at most {max_gap_frames} "
                         "missing frames are filled", file=trial.source,
                         field=f"marker {gap.name}, frame {gap.first_frame}") from None
    if cutoff_hz is not None:
        try:
            filled_markers = {m: lowpass_zero_lag(x, trial.rate_hz, cutoff_hz) for m, x in filled_markers.items()}
        except InputError as exc:
            raise InputError(exc.message, file=trial.source, field="cutoff_hz") from None
    return Landmarks(positions=isb.derive_landmarks(filled_markers, marker_map), filled=filled)


WINDOWS = ("whole", "raising", "lowering", "movement")


def motion_from_trial(trial: MarkerTrial, marker_map: dict, *, name: str, max_gap_frames: int = 10,
                      cutoff_hz: float | None = 6.0, rate_hz: float | None = None, window: str = "whole",
                      threshold_deg: float = 5.0, gravity: np.ndarray | None = None
                      ) -> tuple[RecordedMotion, Landmarks]:
    """The :class:`RecordedMotion` of a marker trial and its landmarks (of the window; the filled
    gaps are in the file's frames): gaps filled, markers low-passed at ``cutoff_hz``
    (``None``: not filtered), landmarks resampled at ``rate_hz`` (``None``: the file's frames),
    then cut to ``window``: the whole trial, the ``raising`` phase (onset to peak elevation),
    ``lowering`` (peak to end) or the ``movement`` (onset to end), by
    :func:`~msk_pipeline.core.signal.movement_phases` on the humerothoracic elevation.

    The kinematics are computed on the whole trial and then cut, so omega and alpha at the
    window's ends use the neighbouring frames; the model frame's reference pose is the scapula's
    at the window's first frame (``reference_frame = 0`` of the result).
    """
    if window not in WINDOWS:
        raise InputError(f"window {window!r}, expected one of {list(WINDOWS)}", file=trial.source, field="window")
    lm = landmarks_from_trial(trial, marker_map, max_gap_frames=max_gap_frames, cutoff_hz=cutoff_hz)
    time_s, positions = trial.time_s, lm.positions
    if rate_hz is not None:
        names = list(positions)
        new_t, stacked = resample(time_s, np.stack([positions[k] for k in names], axis=1), rate_hz)
        time_s, positions = new_t, {k: stacked[:, i] for i, k in enumerate(names)}
    if window == "whole":
        return isb.recorded_motion(positions, time_s, name=name, gravity=gravity), replace(lm, positions=positions)
    elevation = np.degrees(isb.euler_yxy(isb.segment_orientations(positions)["humerus"])[:, 1])
    cut = _window_cut(time_s, elevation, window, threshold_deg, trial.source)
    motion = isb.recorded_motion(positions, time_s, name=name, gravity=gravity, reference_frame=cut.start)
    landmarks = replace(lm, positions={k: v[cut] for k, v in positions.items()})
    return replace(_cut_frames(motion, cut), reference_frame=0), landmarks


def _window_cut(time_s: np.ndarray, elevation_deg: np.ndarray, window: str, threshold_deg: float,
                source: str) -> slice:
    """The frames of ``window`` (not ``whole``) by :func:`~msk_pipeline.core.signal.movement_phases`."""
    try:
        phases = movement_phases(time_s, elevation_deg, threshold_deg=threshold_deg)
    except InputError as exc:
        raise InputError(exc.message, file=source, field="window") from None
    return {"raising": phases.raising(), "lowering": phases.lowering(),
            "movement": slice(phases.onset_frame, phases.end_frame + 1)}[window]


def _cut_frames(motion: RecordedMotion, cut: slice) -> RecordedMotion:
    """``motion`` at the frames ``cut`` (its per-frame fields sliced)."""
    return replace(motion, **{f: getattr(motion, f)[cut] for f in (
        "time_s", "rotation", "omega", "alpha", "gravity_dir", "elevation_axis", "thorax_axes",
        "humerothoracic_deg", "scapulothoracic_deg", "glenohumeral_deg", "elbow_flexion_deg")})


#: gleno-humeral coordinate columns of a ``.mot``/``.sto`` by default: the names of the thoracoscapular
#: model (Seth et al. 2019, its GlenoHumeral joint; the ``ik_*`` columns of seth2019_derived_100Hz.csv)
DEFAULT_COORDINATES = CoordinateNames().model_dump()


def motion_from_coordinates(trial: CoordinateTrial, coordinates: dict[str, str] | None = None, *, name: str,
                            cutoff_hz: float | None = 6.0, rate_hz: float | None = None, window: str = "whole",
                            threshold_deg: float = 5.0, use_elbow: bool = True) -> RecordedMotion:
    """The :class:`RecordedMotion` of joint coordinates: the gleno-humeral Y-X-Y angles named by
    ``coordinates`` (keys ``plane``, ``elevation``, ``axial``, optional ``elbow``; defaults
    :data:`DEFAULT_COORDINATES`) read as the ISB humerus frame in the ISB scapula frame, the scapula
    fixed with the thorax's axes and gravity along the thorax's -Y
    (:func:`msk_pipeline.core.isb.glenohumeral_motion`).  The angles (unwrapped) are low-passed at
    ``cutoff_hz`` (``None``: not filtered), resampled at ``rate_hz`` and cut to ``window`` as the
    markers of :func:`motion_from_trial`; the elbow column, where the file has it and ``use_elbow``,
    gives the elbow flexion (else the forearm is taken extended)."""
    if window not in WINDOWS:
        raise InputError(f"window {window!r}, expected one of {list(WINDOWS)}", file=trial.source, field="window")
    names = {**DEFAULT_COORDINATES, **(coordinates or {})}
    for key in ("plane", "elevation", "axial"):
        if names[key] not in trial.coordinates:
            raise InputError(f"column {names[key]!r} ({key} of the gleno-humeral Y-X-Y) is not in the file; it has "
                             f"{sorted(trial.coordinates)}", file=trial.source, field=f"coordinates.{key}")
    columns = [names["plane"], names["elevation"], names["axial"]]
    with_elbow = use_elbow and names.get("elbow") in trial.coordinates
    if with_elbow:
        columns.append(names["elbow"])
    values = np.stack([np.unwrap(trial.coordinates[c]) for c in columns], axis=1)
    if not np.all(np.isfinite(values)):
        frame, col = np.argwhere(~np.isfinite(values))[0]
        raise InputError(f"column {columns[col]!r} frame {frame}: expected a finite number", file=trial.source,
                         field=f"coordinates, frame {frame}")
    time_s = trial.time_s
    if cutoff_hz is not None:
        rate = 1.0 / float(np.median(np.diff(time_s))) if len(time_s) > 1 else 0.0
        try:
            values = lowpass_zero_lag(values, rate, cutoff_hz)
        except InputError as exc:
            raise InputError(exc.message, file=trial.source, field="cutoff_hz") from None
    if rate_hz is not None:
        time_s, values = resample(time_s, values, rate_hz)
    cut = None if window == "whole" else _window_cut(time_s, np.degrees(values[:, 1]), window, threshold_deg,
                                                     trial.source)
    try:
        motion = isb.glenohumeral_motion(values[:, :3], time_s, name=name,
                                         elbow_rad=values[:, 3] if with_elbow else None)
    except InputError as exc:
        raise InputError(exc.message, file=trial.source, field=exc.field) from None
    return motion if cut is None else _cut_frames(motion, cut)
