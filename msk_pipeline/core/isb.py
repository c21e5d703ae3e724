"""ISB kinematics of the shoulder from landmarks (Wu et al. 2005, J Biomech 38:981-992), per frame.

Landmarks are (F, 3) arrays in metres in any one frame (the laboratory, or a thorax-fixed one),
keyed by their ISB names: ``IJ, PX, C7, T8`` (thorax), ``AA, TS, AI`` (scapula), ``GH, EL, EM``
(humerus) and optionally ``WR`` (wrist centre, mid radial/ulnar styloid) for the elbow angle.
A marker map says how each landmark comes from the markers of a file
(:func:`derive_landmarks`).  Right side only (ISB axes of the right shoulder: X anterior,
Y superior, Z lateral).

Orientations are (F, 3, 3) matrices whose columns are a segment's X, Y, Z axes in the parent
frame.  Angles are in radians here; :func:`recorded_motion` reports degrees.  Sign
conventions of the reported angles:

* humerothoracic and gleno-humeral Y-X-Y: ``(plane, elevation, axial)`` with
  ``R = Ry(plane) Rx(-elevation) Ry(axial)``: elevation >= 0 is ISB's (negative) X rotation with
  its sign flipped; plane 0 = abduction in the coronal plane, +90 deg = forward flexion; axial
  rotation internal positive (ISB).
* scapulothoracic Y-X-Z: ``(protraction, lateral rotation, posterior tilt)`` with
  ``R = Ry(protraction) Rx(-lateral) Rz(tilt)``: lateral (upward) rotation of a right scapula
  is ISB's negative X rotation, reported positive.

The gimbal region of Y-X-Y (elevation within ``gimbal_rad`` of 0 or pi, where only the sum or
difference of plane and axial angles is defined): the plane angle is interpolated in time from
the nearest frames outside the region (held at the ends) and the axial angle takes the rest,
so the triple still reproduces the rotation; plane and axial angles are unwrapped over frames
(continuous, they may leave (-pi, pi]).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from msk_pipeline.core.recorded import TO_ISB, RecordedMotion
from msk_pipeline.errors import InputError

#: ISB-humerus axes <- thesis humerus axes (thesis: X lateral, Y posterior, Z distal;
#: ISB: X anterior, Y proximal, Z lateral), so that ``TO_ISB.T @ HUMERUS_TO_ISB == core.model.A_REST``
HUMERUS_TO_ISB = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])

#: The Seth et al. (2019) TRC marker set (thoracoscapular model; ../shared/reference/mocap_upper_limb).
#: It has the midpoints IJ-C7 (``centijc7``) and PX-T8 (``centpxt8``) but neither PX nor T8: both
#: map to ``centpxt8``, whose midpoint is then ``centpxt8`` itself, and only that midpoint enters
#: the thorax frame (Wu et al. 2005: IJ, C7 and mid PX-T8), so the ISB thorax frame is exact.
#: C7 and EM are reflections: C7 = 2 centijc7 - ij, EM = 2 centelbow - EpL.  No wrist marker.
SETH2019_MARKER_MAP: dict[str, Any] = {
    "IJ": "ij", "C7": {"reflect": ["centijc7", "ij"]}, "PX": "centpxt8", "T8": "centpxt8",
    "AA": "aa", "TS": "ts", "AI": "ai",
    "GH": "gu", "EL": "EpL", "EM": {"reflect": ["centelbow", "EpL"]},
}

#: The pyomeca ``markers_analogs.c3d`` set (subject prefix ``Daphnee:``).  Stand-ins where the ISB
#: landmark has no marker: C7 -> T1 and T8 -> T10 (the nearest spinous processes the set has; the
#: thorax Y axis tilts by a few degrees in the sagittal plane), TS -> SCAP_RS (root of the spine =
#: trigonum spinae).  GH has no marker: it is the functional centre of the scapula and humerus
#: marker clusters (:func:`functional_centre`).  WR (wrist) -> WRIST, a marker between the styloids
#: (STYLu has a 32-frame gap).
_P = "Daphnee:"
PYOMECA_MARKER_MAP: dict[str, Any] = {
    "IJ": _P + "STER", "PX": _P + "XIPH", "C7": _P + "T1", "T8": _P + "T10",
    "AA": _P + "SCAP_AA", "TS": _P + "SCAP_RS", "AI": _P + "SCAP_IA",
    "GH": {"functional": {"proximal": [_P + "SCAP_AA", _P + "SCAP_RS", _P + "SCAP_IA"],
                          "distal": [_P + "EPICl", _P + "EPICm", _P + "ARMl"]}},
    "EL": _P + "EPICl", "EM": _P + "EPICm", "WR": _P + "WRIST",
}

#: the marker maps known by name (a config may name one instead of spelling it out)
MARKER_MAPS: dict[str, dict[str, Any]] = {"seth2019": SETH2019_MARKER_MAP, "pyomeca": PYOMECA_MARKER_MAP}

REQUIRED_LANDMARKS = ("IJ", "PX", "C7", "T8", "AA", "TS", "AI", "GH", "EL", "EM")
OPTIONAL_LANDMARKS = ("WR",)


def _spec_markers(spec: Any, landmark: str) -> list[str]:
    if isinstance(spec, str):
        return [spec]
    if isinstance(spec, Mapping) and len(spec) == 1:
        kind, arg = next(iter(spec.items()))
        if kind in ("midpoint", "reflect") and isinstance(arg, list | tuple) and len(arg) == 2 \
                and all(isinstance(a, str) for a in arg):
            return list(arg)
        if kind == "functional" and isinstance(arg, Mapping) and set(arg) == {"proximal", "distal"} \
                and all(isinstance(m, str) for k in ("proximal", "distal") for m in arg[k]) \
                and all(len(arg[k]) == 3 for k in ("proximal", "distal")):
            return [*arg["proximal"], *arg["distal"]]
    raise InputError(f"landmark {landmark}: {spec!r} is not a marker name, {{midpoint: [a, b]}}, "
                     "{reflect: [a, b]} (= 2a - b) or {functional: {proximal: [3 markers], distal: [3 markers]}}",
                     field=f"marker_map.{landmark}")


def markers_used(marker_map: Mapping[str, Any]) -> list[str]:
    """Marker names a marker map reads, in order of first use (checks the map's form).

    >>> markers_used(SETH2019_MARKER_MAP)
    ['ij', 'centijc7', 'centpxt8', 'aa', 'ts', 'ai', 'gu', 'EpL', 'centelbow']
    """
    missing = [k for k in REQUIRED_LANDMARKS if k not in marker_map]
    unknown = [k for k in marker_map if k not in REQUIRED_LANDMARKS + OPTIONAL_LANDMARKS]
    if missing or unknown:
        raise InputError(f"marker map needs {list(REQUIRED_LANDMARKS)} (optional {list(OPTIONAL_LANDMARKS)}); "
                         f"missing {missing}, unknown {unknown}", field="marker_map")
    names: list[str] = []
    for landmark, spec in marker_map.items():
        names += [m for m in _spec_markers(spec, landmark) if m not in names]
    return names


def derive_landmarks(markers: Mapping[str, np.ndarray], marker_map: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """ISB landmarks (F, 3) from markers (F, 3) by a marker map (landmark -> marker name,
    ``{"midpoint": [a, b]}``, ``{"reflect": [a, b]}`` = 2a - b, or
    ``{"functional": {"proximal": [3 markers], "distal": [3 markers]}}``).

    >>> m = {"a": np.array([[1.0, 0, 0]]), "b": np.array([[3.0, 0, 0]])}
    >>> out = derive_landmarks(m, {"GH": "a", "EM": {"midpoint": ["a", "b"]}, "C7": {"reflect": ["a", "b"]}})
    >>> {k: v.tolist() for k, v in out.items()}
    {'GH': [[1.0, 0.0, 0.0]], 'EM': [[2.0, 0.0, 0.0]], 'C7': [[-1.0, 0.0, 0.0]]}
    """
    out: dict[str, np.ndarray] = {}
    for landmark, spec in marker_map.items():
        for m in _spec_markers(spec, landmark):
            if m not in markers:
                raise InputError(f"landmark {landmark} needs marker {m!r}, which is missing", field=f"marker {m}")
        if isinstance(spec, str):
            out[landmark] = np.asarray(markers[spec], dtype=float)
            continue
        kind, arg = next(iter(spec.items()))
        if kind == "functional":
            out[landmark] = functional_centre([markers[m] for m in arg["proximal"]],
                                              [markers[m] for m in arg["distal"]])
            continue
        a, b = (np.asarray(markers[m], dtype=float) for m in arg)
        out[landmark] = 0.5 * (a + b) if kind == "midpoint" else 2.0 * a - b
    return out


# ---------------------------------------------------------------------------------------------
# Frames
# ---------------------------------------------------------------------------------------------

def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if not np.all(np.isfinite(v)) or np.any(n < 1e-9):
        bad = int(np.flatnonzero(~(np.isfinite(n[..., 0]) & (n[..., 0] >= 1e-9)))[0]) if v.ndim > 1 else 0
        raise InputError(f"{what} is undefined (missing or coincident landmarks) at frame {bad}", field=what)
    return v / n


def _frame(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.stack([x, y, z], axis=-1)


def thorax_frame(ij: np.ndarray, c7: np.ndarray, px: np.ndarray, t8: np.ndarray) -> np.ndarray:
    """ISB thorax axes (F, 3, 3): Y from mid(PX, T8) to mid(IJ, C7); Z normal to the plane
    (IJ, C7, mid(PX, T8)) pointing right; X = Y x Z (anterior)."""
    y = _unit(0.5 * (ij + c7) - 0.5 * (px + t8), "thorax Y axis")
    z = _unit(np.cross(ij - c7, y), "thorax Z axis")
    return _frame(np.cross(y, z), y, z)


def scapula_frame(aa: np.ndarray, ts: np.ndarray, ai: np.ndarray) -> np.ndarray:
    """ISB scapula axes (F, 3, 3): Z from TS to AA; X normal to the plane (AI, AA, TS) pointing
    forward; Y = Z x X (superior).  Right scapula."""
    z = _unit(aa - ts, "scapula Z axis")
    x = _unit(np.cross(ts - ai, z), "scapula X axis")
    return _frame(x, np.cross(z, x), z)


def humerus_frame(gh: np.ndarray, el: np.ndarray, em: np.ndarray) -> np.ndarray:
    """ISB humerus axes (F, 3, 3), option 1: Y from mid(EL, EM) to GH; X normal to the plane
    (EL, EM, GH) pointing forward; Z = X x Y (lateral).  Right humerus."""
    y = _unit(gh - 0.5 * (el + em), "humerus Y axis")
    x = _unit(np.cross(y, el - em), "humerus X axis")
    return _frame(x, y, np.cross(x, y))


def _cluster_frames(points: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    p0, p1, p2 = (np.asarray(p, dtype=float) for p in points)
    x = _unit(p1 - p0, "cluster axis")
    z = _unit(np.cross(x, p2 - p0), "cluster normal")
    return _frame(x, np.cross(z, x), z), p0


def functional_centre(proximal: list[np.ndarray], distal: list[np.ndarray]) -> np.ndarray:
    """The joint centre (F, 3) of two segments, each tracked by three markers (F, 3): the point
    fixed in both cluster frames that best fits all frames (least squares; the symmetric centre
    of rotation estimation, SCoRE, Ehrig et al. 2006, J Biomech 39:2798), placed per frame at
    the mean of its two cluster images."""
    rp, op = _cluster_frames(proximal)
    rd, od = _cluster_frames(distal)
    a = np.concatenate([rp, -rd], axis=2).reshape(-1, 6)
    b = (od - op).reshape(-1)
    cp, cd = np.linalg.lstsq(a, b, rcond=None)[0].reshape(2, 3)
    return 0.5 * (np.einsum("fij,j->fi", rp, cp) + op + np.einsum("fij,j->fi", rd, cd) + od)


# ---------------------------------------------------------------------------------------------
# Euler angles
# ---------------------------------------------------------------------------------------------

def _rot(axis: int, angle: np.ndarray) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.zeros(angle.shape + (3, 3))
    r[..., axis, axis] = 1.0
    r[..., i, i] = c
    r[..., j, j] = c
    r[..., i, j] = -s
    r[..., j, i] = s
    return r


def yxy_matrix(plane: np.ndarray, elevation: np.ndarray, axial: np.ndarray) -> np.ndarray:
    """``Ry(plane) Rx(-elevation) Ry(axial)``, (..., 3, 3)."""
    return _rot(1, plane) @ _rot(0, -np.asarray(elevation, dtype=float)) @ _rot(1, axial)


def yxz_matrix(protraction: np.ndarray, lateral: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    """``Ry(protraction) Rx(-lateral) Rz(tilt)``, (..., 3, 3)."""
    return _rot(1, protraction) @ _rot(0, -np.asarray(lateral, dtype=float)) @ _rot(2, tilt)


def _fill_in_time(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``values`` at invalid frames interpolated (on the unwrapped valid values) from valid ones."""
    if valid.all():
        return values
    idx = np.arange(len(values))
    if not valid.any():
        return np.zeros_like(values)
    return np.interp(idx, idx[valid], np.unwrap(values[valid]))


def euler_yxy(r: np.ndarray, *, gimbal_rad: float = 1e-6) -> np.ndarray:
    """(plane, elevation, axial) (F, 3) rad of orientations (F, 3, 3) as ``yxy_matrix``; elevation in
    [0, pi], plane and axial continuous over frames, the gimbal region as the module says."""
    r = np.asarray(r, dtype=float)
    elev = np.arccos(np.clip(r[:, 1, 1], -1.0, 1.0))
    regular = np.sin(elev) > np.sin(gimbal_rad)
    plane = np.arctan2(-r[:, 0, 1], -r[:, 2, 1])
    axial = np.arctan2(-r[:, 1, 0], r[:, 1, 2])
    plane = _fill_in_time(np.where(regular, plane, 0.0), regular)
    # gimbal: Ry(p) Rx(0) Ry(a) = Ry(p + a); Ry(p) Rx(-pi) Ry(a) = Ry(p - a) Rx(-pi)
    near_zero = r[:, 1, 1] > 0
    turn = np.arctan2(np.where(near_zero, r[:, 0, 2], -r[:, 0, 2]), r[:, 0, 0])
    axial_g = np.where(near_zero, turn - plane, plane - turn)
    axial = np.where(regular, axial, axial_g)
    return np.stack([np.unwrap(plane), elev, np.unwrap(axial)], axis=1)


def euler_yxz(r: np.ndarray) -> np.ndarray:
    """(protraction, lateral rotation, tilt) (F, 3) rad of orientations (F, 3, 3) as ``yxz_matrix``;
    the middle angle in [-pi/2, pi/2] (its gimbal, a scapula rotated 90 deg, does not occur)."""
    r = np.asarray(r, dtype=float)
    lateral = np.arcsin(np.clip(r[:, 1, 2], -1.0, 1.0))
    protraction = np.arctan2(r[:, 0, 2], r[:, 2, 2])
    tilt = np.arctan2(r[:, 1, 0], r[:, 1, 1])
    return np.stack([np.unwrap(protraction), lateral, np.unwrap(tilt)], axis=1)


# ---------------------------------------------------------------------------------------------
# Angular velocity and acceleration from the rotations
# ---------------------------------------------------------------------------------------------

def _log_relative(r: np.ndarray, later: np.ndarray, earlier: np.ndarray) -> np.ndarray:
    """Rotation vectors of ``R[later] R[earlier]^T`` (F, 3)."""
    return Rotation.from_matrix(r[later] @ np.swapaxes(r[earlier], 1, 2)).as_rotvec()


def angular_velocity(r: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Angular velocity (F, 3) rad/s, in the parent frame, of orientations (F, 3, 3) sampled at
    ``time_s``, from the rotation vectors of relative rotations (not from angle derivatives).

    Interior frames: ``log(R[f+1] R[f-1]^T) / (t[f+1] - t[f-1])``.  End frames: the one-sided
    second-order formula from the logs over one and two steps, ``L_k = log(R[k] R[0]^T) =
    h_k omega + h_k^2 omega' / 2 + O(h^3)`` (Magnus expansion), solved for omega.  Exact for
    a constant rate about a fixed axis (while neighbours differ by less than pi); second order
    in the step otherwise (uniform sampling).
    """
    r = np.asarray(r, dtype=float)
    t = np.asarray(time_s, dtype=float)
    n = len(t)
    if n < 2 or r.shape != (n, 3, 3) or np.any(np.diff(t) <= 0):
        raise InputError("need (F, 3, 3) rotations at F >= 2 increasing times", field="rotation")
    if n == 2:
        w = _log_relative(r, np.array([1]), np.array([0]))[0] / (t[1] - t[0])
        return np.stack([w, w])
    omega = np.empty((n, 3))
    omega[1:-1] = _log_relative(r, np.arange(2, n), np.arange(n - 2)) / (t[2:] - t[:-2])[:, None]
    for end, one, two in ((0, 1, 2), (n - 1, n - 2, n - 3)):
        logs = _log_relative(r, np.array([one, two]), np.array([end, end]))
        h1, h2 = t[one] - t[end], t[two] - t[end]
        omega[end] = (logs[0] * h2 ** 2 - logs[1] * h1 ** 2) / (h1 * h2 * (h2 - h1))
    return omega


def _lagrange(t_from: np.ndarray, y_from: np.ndarray, t_at: float) -> np.ndarray:
    """The polynomial through (t_from, y_from) (k, 3) at ``t_at``."""
    out = np.zeros(y_from.shape[1])
    for i, ti in enumerate(t_from):
        others = np.delete(t_from, i)
        out += y_from[i] * np.prod((t_at - others) / (ti - others))
    return out


def angular_acceleration(omega: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Time derivative (F, 3) of the angular velocity of :func:`angular_velocity` (in the parent
    frame, where it is the plain derivative of the vector).

    Central differences over the frames whose omega is itself central (2 .. F-3), so the
    smooth O(h^2) error of omega is differentiated; the two frames at each end are
    extrapolated by the parabola through the three nearest of those (second order too).
    Fewer than 7 frames: plain central differences.
    """
    omega = np.asarray(omega, dtype=float)
    t = np.asarray(time_s, dtype=float)
    n = len(t)
    if n < 7:
        return np.gradient(omega, t, axis=0, edge_order=2 if n > 2 else 1)
    alpha = np.empty_like(omega)
    alpha[2:-2] = (omega[3:-1] - omega[1:-3]) / (t[3:-1] - t[1:-3])[:, None]
    for k, near in ((0, [2, 3, 4]), (1, [2, 3, 4]), (n - 2, [n - 3, n - 4, n - 5]), (n - 1, [n - 3, n - 4, n - 5])):
        alpha[k] = _lagrange(t[near], alpha[near], t[k])
    return alpha


# ---------------------------------------------------------------------------------------------
# The recorded motion
# ---------------------------------------------------------------------------------------------

def elbow_flexion(gh: np.ndarray, el: np.ndarray, em: np.ndarray, wr: np.ndarray | None) -> np.ndarray:
    """Elbow flexion (F,) rad: angle between the humerus long axis (GH -> mid(EL, EM)) and the
    forearm (mid(EL, EM) -> wrist centre); 0 = extended; NaN for every frame without a wrist."""
    ejc = 0.5 * (el + em)
    if wr is None:
        return np.full(len(gh), np.nan)
    u, v = _unit(ejc - gh, "humerus long axis"), _unit(wr - ejc, "forearm axis")
    return np.arccos(np.clip(np.einsum("fi,fi->f", u, v), -1.0, 1.0))


def segment_orientations(landmarks: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Thorax (in the landmarks' frame), scapula and humerus (both in the thorax) orientations."""
    missing = [k for k in REQUIRED_LANDMARKS if k not in landmarks]
    if missing:
        raise InputError(f"landmarks {missing} missing; have {sorted(landmarks)}", field="landmarks")
    lm = {k: np.asarray(v, dtype=float) for k, v in landmarks.items()}
    n = len(lm["IJ"])
    for k in REQUIRED_LANDMARKS:
        if lm[k].shape != (n, 3):
            raise InputError(f"landmark {k} has shape {lm[k].shape}, expected ({n}, 3)", field=f"landmark {k}")
    thorax = thorax_frame(lm["IJ"], lm["C7"], lm["PX"], lm["T8"])
    t_inv = np.swapaxes(thorax, 1, 2)
    return {"thorax": thorax,
            "scapula": t_inv @ scapula_frame(lm["AA"], lm["TS"], lm["AI"]),
            "humerus": t_inv @ humerus_frame(lm["GH"], lm["EL"], lm["EM"])}


def recorded_motion(landmarks: Mapping[str, np.ndarray], time_s: np.ndarray, *, name: str,
                    reference_frame: int = 0, gravity: np.ndarray | None = None,
                    gimbal_rad: float = 1e-6) -> RecordedMotion:
    """The :class:`RecordedMotion` of a trial from its ISB landmarks (F, 3) and times (F,).

    The model frame at frame f is the thorax frame carried by the scapula from its pose at
    ``reference_frame``: thorax-frame vectors map by ``M_f = TO_ISB.T @ S_ref @ S_f.T``.  The
    humerus rotation is ``M_f @ H_f @ HUMERUS_TO_ISB`` (= ``TO_ISB.T @ S_ref @ GH_f @
    HUMERUS_TO_ISB``, the gleno-humeral rotation); omega and alpha are the humerus's relative to
    the thorax (:func:`angular_velocity`), expressed by ``M_f``.  ``gravity``: the direction of
    gravity in the landmarks' frame (e.g. ``(0, 0, -1)`` for a Z-up laboratory); ``None`` takes
    the thorax's -Y (an upright trunk; the only choice for thorax-fixed data).
    ``elevation_axis`` is minus the floating X axis of the humerothoracic Y-X-Y sequence (the axis
    about which a positive rotation raises the arm, as ``core.kinematics.elevation_axis``).
    """
    seg = segment_orientations(landmarks)
    wr = landmarks.get("WR")
    lm = {k: np.asarray(landmarks[k], dtype=float) for k in ("GH", "EL", "EM")}
    elbow = elbow_flexion(lm["GH"], lm["EL"], lm["EM"], None if wr is None else np.asarray(wr, dtype=float))
    return _motion(seg, time_s, elbow, name=name, reference_frame=reference_frame, gravity=gravity,
                   gimbal_rad=gimbal_rad)


def glenohumeral_motion(angles_rad: np.ndarray, time_s: np.ndarray, *, name: str,
                        elbow_rad: np.ndarray | None = None, gimbal_rad: float = 1e-6) -> RecordedMotion:
    """The :class:`RecordedMotion` of gleno-humeral Y-X-Y coordinates (F, 3) rad (plane of elevation,
    elevation, axial rotation, as :func:`yxy_matrix`: the ISB humerus frame in the ISB scapula frame)
    with the scapula fixed in the thorax along the thorax's axes (so that the model frame is the
    thorax frame and zero coordinates are the model's rest) and gravity along the
    thorax's -Y.  The same as :func:`recorded_motion` of markers moving the humerus by these angles
    on that still scapula.  ``elbow_rad`` (F,): elbow flexion (None: the forearm taken extended).
    """
    angles = np.asarray(angles_rad, dtype=float)
    n = len(angles)
    if angles.shape != (n, 3):
        raise InputError(f"need (F, 3) gleno-humeral angles, got shape {angles.shape}", field="coordinates")
    scap = np.tile(np.eye(3), (n, 1, 1))
    seg = {"thorax": np.tile(np.eye(3), (n, 1, 1)), "scapula": scap,
           "humerus": scap @ yxy_matrix(angles[:, 0], angles[:, 1], angles[:, 2])}
    elbow = np.full(n, np.nan) if elbow_rad is None else np.asarray(elbow_rad, dtype=float)
    return _motion(seg, time_s, elbow, name=name, reference_frame=0, gravity=None, gimbal_rad=gimbal_rad)


def _motion(seg: Mapping[str, np.ndarray], time_s: np.ndarray, elbow: np.ndarray, *, name: str,
            reference_frame: int, gravity: np.ndarray | None, gimbal_rad: float) -> RecordedMotion:
    """The :class:`RecordedMotion` of segment orientations (``thorax`` in the landmarks' frame, ``scapula``
    and ``humerus`` in the thorax), as :func:`recorded_motion` describes."""
    time_s = np.asarray(time_s, dtype=float)
    n = len(time_s)
    if len(seg["thorax"]) != n or n < 2 or np.any(np.diff(time_s) <= 0):
        raise InputError(f"need increasing times, one per landmark frame ({len(seg['thorax'])}), at least 2",
                         field="time_s")
    if not 0 <= reference_frame < n:
        raise InputError(f"reference_frame {reference_frame} outside 0..{n - 1}", field="reference_frame")
    scap, hum = seg["scapula"], seg["humerus"]
    gh = np.swapaxes(scap, 1, 2) @ hum
    m = TO_ISB.T @ scap[reference_frame] @ np.swapaxes(scap, 1, 2)          # thorax -> model, (F, 3, 3)
    ht = euler_yxy(hum, gimbal_rad=gimbal_rad)
    omega_t = angular_velocity(hum, time_s)
    alpha_t = angular_acceleration(omega_t, time_s)
    if gravity is None:
        g_t = np.tile([0.0, -1.0, 0.0], (n, 1))
    else:
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.linalg.norm(g) > 0:
            raise InputError(f"gravity {gravity!r} must be a non-zero 3-vector", field="gravity")
        g_t = np.einsum("fji,j->fi", seg["thorax"], g / np.linalg.norm(g))
    floating_x = np.stack([np.cos(ht[:, 0]), np.zeros(n), -np.sin(ht[:, 0])], axis=1)

    def to_model(v: np.ndarray) -> np.ndarray:
        return np.einsum("fij,fj->fi", m, v)

    return RecordedMotion(
        name=name, time_s=time_s, rotation=TO_ISB.T @ scap[reference_frame] @ gh @ HUMERUS_TO_ISB,
        omega=to_model(omega_t), alpha=to_model(alpha_t), gravity_dir=to_model(g_t),
        elevation_axis=to_model(-floating_x), thorax_axes=m,
        humerothoracic_deg=np.degrees(ht), scapulothoracic_deg=np.degrees(euler_yxz(scap)),
        glenohumeral_deg=np.degrees(euler_yxy(gh, gimbal_rad=gimbal_rad)),
        elbow_flexion_deg=np.degrees(elbow), reference_frame=reference_frame)
