"""Thesis frames measured on scan meshes (Section 8.1): GH centre, humerus axis, COG.

Everything here is in millimetres in the scan frame of the meshes unless a name
says otherwise.  The frames of the model (decided in docs/interpretation.md):

* global G: origin at the gleno-humeral (GH) centre, X lateral, Y superior,
  Z posterior;
* humerus H: origin at the humerus centre of gravity (COG), X lateral,
  Y posterior, Z distal; at rest H is G relabelled (H.x = G.x, H.y = G.z,
  H.z = -G.y), i.e. ``p_h = A_REST.T @ p_g + gh_h``.

The GH centre is the centre of a least-squares sphere fitted to the humeral
head (:func:`fit_humeral_head`), the long axis is the principal axis of the
shaft (:func:`humerus_long_axis`).  Lateral/superior/posterior come from
config overrides or from anatomy (:func:`anatomical_lateral`): superior is
minus the humerus axis (arm hanging at rest), lateral the bisector, in the
horizontal plane, of the scapula-centroid -> GH direction (scapular plane,
about 30-40 deg anterior of coronal) and the clavicle axis pointing to the
acromial end (about 20-30 deg posterior of coronal); posterior completes the
triad (right shoulder: posterior = lateral x superior; a left shoulder gets the
mirror image, so its scan->global map has determinant -1 and the model sees a
right shoulder).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from msk_pipeline.core.model import A_REST
from msk_pipeline.errors import MskError

#: Surface samples used for the fits (area-weighted, fixed seed, so uneven meshing does not bias them).
N_SAMPLES = 20000


@dataclass(frozen=True)
class SphereFit:
    """A fitted sphere: centre (3,) and radius in the units of the points, RMS residual."""

    center: np.ndarray
    radius: float
    rms: float
    n_points: int


def fit_sphere(points, weights=None, *, refine: bool = True) -> SphereFit:
    """Least-squares sphere through ``points`` (N, 3).

    Algebraic fit (``|p|^2 = 2 c.p + d``), then Gauss-Newton on the geometric
    residual ``|p - c| - r``.

    >>> import numpy as np
    >>> t = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    >>> p = np.c_[np.cos(t), np.sin(t), np.zeros(7)] * 2 + [1, 2, 3]
    >>> p = np.r_[p, [[1, 2, 5], [1, 2, 1]]]
    >>> s = fit_sphere(p)
    >>> [round(float(x), 6) for x in s.center], round(s.radius, 6)
    ([1.0, 2.0, 3.0], 2.0)
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 4:
        raise MskError(f"a sphere fit needs at least 4 points in 3D, got array of shape {p.shape}")
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=float)
    shift = np.average(p, axis=0, weights=w)
    q = p - shift
    sw = np.sqrt(w)
    A = np.c_[2.0 * q, np.ones(len(q))] * sw[:, None]
    b = (q * q).sum(axis=1) * sw
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = x[:3]
    r = float(np.sqrt(max(x[3] + c @ c, 0.0)))
    if refine:
        for _ in range(20):
            d = q - c
            dist = np.linalg.norm(d, axis=1)
            dist = np.where(dist > 0, dist, 1e-12)
            res = dist - r
            J = np.c_[-d / dist[:, None], -np.ones(len(q))]
            step, *_ = np.linalg.lstsq(J * sw[:, None], -res * sw, rcond=None)
            c = c + step[:3]
            r = r + float(step[3])
            if np.linalg.norm(step) < 1e-10 * max(r, 1.0):
                break
    res = np.linalg.norm(q - c, axis=1) - r
    rms = float(np.sqrt(np.average(res ** 2, weights=w)))
    return SphereFit(center=c + shift, radius=abs(r), rms=rms, n_points=len(p))


def principal_axis(points) -> np.ndarray:
    """Unit direction of largest spread of ``points`` (N, 3) (sign not fixed)."""
    p = np.asarray(points, dtype=float)
    _, _, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)
    return vt[0]


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-12:
        raise MskError(f"direction {v.tolist()} has zero length")
    return v / n


def humerus_long_axis(points, *, proximal_hint, shaft_range=(0.3, 0.8), iterations: int = 3):
    """Long axis of the humerus from its shaft, oriented proximal -> distal.

    ``points`` (N, 3) are humerus surface points; ``proximal_hint`` (3,) is a point
    on the shoulder side (e.g. the scapula centroid): the end nearer to it is
    proximal.  The axis is the principal axis of the points between
    ``shaft_range`` fractions of the length from the proximal end, iterated.

    Returns ``(axis (3,), point_on_axis (3,))`` where the point is the centroid of
    the shaft points.
    """
    p = np.asarray(points, dtype=float)
    hint = np.asarray(proximal_hint, dtype=float)
    centre = p.mean(axis=0)
    axis = principal_axis(p)
    if (hint - centre) @ axis > 0:
        axis = -axis
    for _ in range(iterations):
        s = (p - centre) @ axis
        lo, hi = s.min(), s.max()
        length = hi - lo
        keep = (s >= lo + shaft_range[0] * length) & (s <= lo + shaft_range[1] * length)
        if keep.sum() < 10:
            break
        shaft = p[keep]
        centre = shaft.mean(axis=0)
        new = principal_axis(shaft)
        axis = new if new @ axis > 0 else -new
    return axis, centre


def fit_humeral_head(points, *, axis, proximal_fraction: float = 0.25, k_mad: float = 2.5,
                     min_threshold: float = 0.5, max_iter: int = 100) -> SphereFit:
    """Sphere fit to the humeral head, trimmed iteratively.

    Candidate points are the proximal ``proximal_fraction`` of the humerus along
    ``axis`` (proximal -> distal), i.e. above the surgical neck.  Each iteration
    refits on the points whose residual is below ``max(k_mad * sigma, min_threshold)``
    (sigma from the median absolute deviation), so the tubercles and the neck fall
    out and the articular surface remains.
    """
    p = np.asarray(points, dtype=float)
    a = _unit(axis)
    s = p @ a
    length = s.max() - s.min()
    cand = p[s <= s.min() + proximal_fraction * length]
    fit = fit_sphere(cand)
    keep = np.ones(len(cand), dtype=bool)
    for _ in range(max_iter):
        res = np.linalg.norm(cand - fit.center, axis=1) - fit.radius
        sigma = 1.4826 * np.median(np.abs(res - np.median(res)))
        new_keep = np.abs(res) <= max(k_mad * sigma, min_threshold)
        if new_keep.sum() < 10:
            break
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
        fit = fit_sphere(cand[keep])
    return fit


def anatomical_lateral(*, gh, superior, scapula_centroid, clavicle_points):
    """Default lateral direction (unit, perpendicular to ``superior``), from anatomy.

    Bisector of two horizontal directions: scapula centroid -> GH centre (the
    scapular plane points anterior of coronal) and the clavicle principal axis
    oriented towards the GH centre (posterior of coronal).
    """
    sup = _unit(superior)
    gh = np.asarray(gh, dtype=float)

    def horiz(v):
        v = np.asarray(v, dtype=float)
        return v - (v @ sup) * sup

    d1 = horiz(gh - np.asarray(scapula_centroid, dtype=float))
    cl = np.asarray(clavicle_points, dtype=float)
    ax = principal_axis(cl)
    if (gh - cl.mean(axis=0)) @ ax < 0:
        ax = -ax
    d2 = horiz(ax)
    n1, n2 = np.linalg.norm(d1), np.linalg.norm(d2)
    if n1 < 1e-9 or n2 < 1e-9:
        raise MskError("cannot find the lateral direction from the scapula and clavicle; "
                       "give meshes.frames.lateral")
    return _unit(d1 / n1 + d2 / n2)


def _angle_deg(u, v) -> float:
    return float(np.degrees(np.arccos(np.clip(_unit(u) @ _unit(v), -1.0, 1.0))))


def orthonormal_axes(*, superior, lateral=None, posterior=None, side: str = "right",
                     tolerance_deg: float = 10.0) -> np.ndarray:
    """Rows (lateral, superior, posterior) of the scan -> global rotation.

    ``superior`` is kept exactly; ``lateral`` is made perpendicular to it;
    ``posterior`` completes the triad (right: ``lateral x superior``; left: its
    negative, a mirror).  With only ``posterior`` given, lateral follows from it.
    Given directions more than ``tolerance_deg`` away from the result raise.

    >>> R = orthonormal_axes(superior=[0, 0, 1], lateral=[-1, 0, 0.1])
    >>> (R.round(6) + 0.0).tolist()
    [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
    """
    sgn = 1.0 if side == "right" else -1.0
    S = _unit(superior)
    if lateral is None and posterior is None:
        raise MskError("need a lateral or a posterior direction")
    if lateral is not None:
        L0 = _unit(lateral)
        L = L0 - (L0 @ S) * S
        if np.linalg.norm(L) < 0.5:
            raise MskError(f"lateral {L0.round(3).tolist()} is within 30 deg of superior "
                           f"{S.round(3).tolist()}", field="meshes.frames.lateral")
        L = _unit(L)
        if _angle_deg(L, L0) > tolerance_deg:
            raise MskError(f"lateral is {_angle_deg(L, L0):.1f} deg from perpendicular to superior "
                           f"(tolerance {tolerance_deg} deg)", field="meshes.frames.lateral")
        P = sgn * np.cross(L, S)
        if posterior is not None and _angle_deg(P, posterior) > tolerance_deg:
            raise MskError(f"posterior is {_angle_deg(P, posterior):.1f} deg from the "
                           f"direction lateral x superior of a {side} shoulder (tolerance "
                           f"{tolerance_deg} deg)", field="meshes.frames.posterior")
    else:
        P0 = _unit(posterior)
        P = P0 - (P0 @ S) * S
        if np.linalg.norm(P) < 0.5:
            raise MskError("posterior is within 30 deg of superior", field="meshes.frames.posterior")
        P = _unit(P)
        if _angle_deg(P, P0) > tolerance_deg:
            raise MskError(f"posterior is {_angle_deg(P, P0):.1f} deg from perpendicular to "
                           f"superior (tolerance {tolerance_deg} deg)", field="meshes.frames.posterior")
        L = sgn * np.cross(S, P)
    return np.vstack([L, S, P])


def homogeneous(R, t) -> np.ndarray:
    """4x4 matrix ``[[R, t], [0, 1]]``."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def apply(T, points) -> np.ndarray:
    """Apply a 4x4 transform to points (..., 3)."""
    p = np.asarray(points, dtype=float)
    return p @ T[:3, :3].T + T[:3, 3]


@dataclass(frozen=True)
class ShoulderFrames:
    """Frames measured on the meshes (mm, scan frame) and the transforms to the model frames."""

    side: str
    gh_scan: np.ndarray            # (3,) GH centre
    cog_scan: np.ndarray           # (3,) humerus COG (origin of H)
    rotation: np.ndarray           # (3, 3) rows = global X, Y, Z (lateral, superior, posterior) in scan
    humerus_axis_scan: np.ndarray  # (3,) unit, proximal -> distal
    humerus_top_scan: np.ndarray   # (3,) most superior point of the humerus
    humerus_length_mm: float       # extent of the humerus along its long axis
    head_radius_mm: float
    head_rms_mm: float
    sources: dict = field(default_factory=dict)

    @property
    def scan_to_global(self) -> np.ndarray:
        """4x4: ``p_g = R (p_scan - gh)`` (mm)."""
        return homogeneous(self.rotation, -self.rotation @ self.gh_scan)

    @property
    def scan_to_humerus(self) -> np.ndarray:
        """4x4: ``p_h = A_REST^T R (p_scan - cog)`` (mm), the humerus frame at rest."""
        Rh = A_REST.T @ self.rotation
        return homogeneous(Rh, -Rh @ self.cog_scan)

    @property
    def gh_humerus_mm(self) -> np.ndarray:
        return apply(self.scan_to_humerus, self.gh_scan)

    @property
    def humerus_top_humerus_mm(self) -> np.ndarray:
        return apply(self.scan_to_humerus, self.humerus_top_scan)

    def to_global(self, points) -> np.ndarray:
        return apply(self.scan_to_global, points)

    def to_humerus(self, points) -> np.ndarray:
        return apply(self.scan_to_humerus, points)

    def to_frame(self, points, frame: str) -> np.ndarray:
        """Scan points into ``frame`` ('scan', 'global' or 'humerus')."""
        if frame == "scan":
            return np.asarray(points, dtype=float)
        if frame == "global":
            return self.to_global(points)
        if frame == "humerus":
            return self.to_humerus(points)
        raise ValueError(f"unknown frame {frame!r}")

    def to_dict(self) -> dict:
        """JSON-ready description (floats rounded to 1e-10, far below any tolerance, so that
        last-bit differences of the arithmetic do not change the bytes)."""
        def r(x):
            a = np.asarray(x, dtype=float)
            if a.ndim == 0 and not np.isfinite(a):
                return None
            return (np.round(a, 10) + 0.0).tolist()
        return {
            "side": self.side,
            "units": "mm",
            "gh_center_humerus_mm": r(self.gh_humerus_mm),
            "humerus_top_humerus_mm": r(self.humerus_top_humerus_mm),
            "humerus_length_mm": r(self.humerus_length_mm),
            "head_radius_mm": r(self.head_radius_mm),
            "head_fit_rms_mm": r(self.head_rms_mm),
            "gh_center_scan_mm": r(self.gh_scan),
            "humerus_cog_scan_mm": r(self.cog_scan),
            "humerus_axis_scan": r(self.humerus_axis_scan),
            "humerus_top_scan_mm": r(self.humerus_top_scan),
            "scan_to_global": r(self.scan_to_global),
            "scan_to_humerus": r(self.scan_to_humerus),
            "sources": dict(sorted(self.sources.items())),
        }

    @classmethod
    def from_dict(cls, d: dict) -> ShoulderFrames:
        """Inverse of :meth:`to_dict` (up to its rounding)."""
        T = np.asarray(d["scan_to_global"], dtype=float)
        return cls(side=d["side"], gh_scan=np.asarray(d["gh_center_scan_mm"], float),
                   cog_scan=np.asarray(d["humerus_cog_scan_mm"], float), rotation=T[:3, :3],
                   humerus_axis_scan=np.asarray(d["humerus_axis_scan"], float),
                   humerus_top_scan=np.asarray(d["humerus_top_scan_mm"], float),
                   humerus_length_mm=float(d["humerus_length_mm"]),
                   head_radius_mm=_nan(d["head_radius_mm"]), head_rms_mm=_nan(d["head_fit_rms_mm"]),
                   sources=dict(d.get("sources", {})))


def _nan(x) -> float:
    return float("nan") if x is None else float(x)


def surface_samples(mesh: trimesh.Trimesh, count: int = N_SAMPLES, seed: int = 0) -> np.ndarray:
    """Area-weighted surface samples (deterministic for a given mesh and seed)."""
    pts, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(pts, dtype=float)


def build_frames(humerus: trimesh.Trimesh, scapula: trimesh.Trimesh, clavicle: trimesh.Trimesh, *,
                 overrides=None, side: str = "right") -> ShoulderFrames:
    """Measure the thesis frames on the bone meshes (scan frame, mm).

    ``overrides`` is a :class:`msk_pipeline.config.mesh.FrameOverrides` (or None);
    any of its values replaces the measured one.
    """
    from msk_pipeline.config.mesh import FrameOverrides

    ov = overrides or FrameOverrides()
    sources: dict[str, str] = {}
    hp = surface_samples(humerus)
    scap_c = np.asarray(scapula.vertices, float).mean(axis=0)

    if ov.humerus_axis is not None:
        axis = _unit(ov.humerus_axis)
        axis_point = hp.mean(axis=0)
        sources["humerus_axis"] = "override"
    else:
        axis, axis_point = humerus_long_axis(hp, proximal_hint=scap_c)
        sources["humerus_axis"] = "shaft principal axis"

    if ov.gh_center_mm is not None:
        gh = np.asarray(ov.gh_center_mm, float)
        head_r, head_rms = float("nan"), float("nan")
        sources["gh_center"] = "override"
    else:
        fit = fit_humeral_head(hp, axis=axis)
        gh, head_r, head_rms = fit.center, fit.radius, fit.rms
        sources["gh_center"] = "humeral head sphere fit"

    if ov.superior is not None:
        sup = _unit(ov.superior)
        sources["superior"] = "override"
    else:
        sup = -axis
        sources["superior"] = "minus humerus axis"

    if ov.lateral is None and ov.posterior is None:
        lat = anatomical_lateral(gh=gh, superior=sup, scapula_centroid=scap_c,
                                 clavicle_points=np.asarray(clavicle.vertices, float))
        sources["lateral"] = "bisector of scapula->GH and clavicle axis"
    else:
        lat = ov.lateral
        sources["lateral"] = "override" if ov.lateral is not None else "from posterior"
    sources["posterior"] = "override" if ov.posterior is not None else "completes the triad"
    R = orthonormal_axes(superior=sup, lateral=lat, posterior=ov.posterior, side=side)

    v = np.asarray(humerus.vertices, float)
    s = (v - axis_point) @ axis
    s_top, s_bottom = s.min(), s.max()
    length = float(s_bottom - s_top)
    top = v[np.argmax(v @ R[1])]

    if ov.humerus_cog_mm is not None:
        cog = np.asarray(ov.humerus_cog_mm, float)
        sources["humerus_cog"] = "override"
    elif ov.cog_method == "bone_centroid":
        cog = np.asarray(humerus.center_mass, float)
        sources["humerus_cog"] = "humerus mesh volume centroid"
    else:
        cog = axis_point + axis * (0.5 * (s_top + s_bottom))
        sources["humerus_cog"] = "long axis at half the humerus length"
    return ShoulderFrames(side=side, gh_scan=np.asarray(gh, float), cog_scan=np.asarray(cog, float),
                          rotation=R, humerus_axis_scan=axis, humerus_top_scan=top,
                          humerus_length_mm=length, head_radius_mm=float(head_r),
                          head_rms_mm=float(head_rms), sources=sources)
