"""Cross-sections in the torus plane: torus centres and the bone ellipse (Section 7.2, 8.2.3).

The torus plane is the horizontal plane through the gleno-humeral centre: in
the humerus frame at rest, ``z_h = gh_h[2]`` (normal along humerus Z, i.e.
global Y).  A muscle part's section there is covered by a regular node grid
(``spacing_mm``), whose k-means centroids are the torus centres (Step I); the
radius of each torus is ``|z_torus - z_origin|`` in the humerus frame (Step II).
The humerus section in the same plane is replaced by the ellipse with the same
area centroid and second moments along humerus X and Y (Case A, Eq. 7.20).

Meshes come in the scan frame with the 4x4 scan -> humerus transform; 2D
coordinates returned are humerus-frame x, y (mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import trimesh
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.ops import nearest_points, unary_union

from msk_pipeline.errors import MskError
from msk_pipeline.mesh.attachments import kmeans_centres


def section_polygon(mesh: trimesh.Trimesh, *, to_humerus, z_mm: float):
    """Section of ``mesh`` (scan frame) by the plane ``z_h = z_mm`` as a shapely geometry.

    Returns an empty geometry when the plane misses the mesh.
    """
    m = mesh.copy()
    m.apply_transform(np.asarray(to_humerus, dtype=float))
    path = m.section(plane_normal=[0.0, 0.0, 1.0], plane_origin=[0.0, 0.0, float(z_mm)])
    if path is None:
        return Polygon()
    to_2d = np.eye(4)
    to_2d[2, 3] = -float(z_mm)
    planar, _ = path.to_2D(to_2D=to_2d)
    polys = [p for p in planar.polygons_full if p is not None and not p.is_empty]
    if not polys:
        return Polygon()
    return unary_union([p.buffer(0) for p in polys])


def part_section(mesh: trimesh.Trimesh, *, to_humerus, z_mm: float, gh_z_mm: float, name: str):
    """Like :func:`section_polygon`; a miss raises :class:`MskError` with the heights.

    Heights are given above the GH centre along global Y (superior), in mm.
    """
    poly = section_polygon(mesh, to_humerus=to_humerus, z_mm=z_mm)
    if poly.is_empty or poly.area <= 0:
        z = (np.asarray(mesh.vertices, float) @ np.asarray(to_humerus)[2, :3]
             + np.asarray(to_humerus)[2, 3])
        lo, hi = gh_z_mm - z.max(), gh_z_mm - z.min()
        plane = gh_z_mm - z_mm
        raise MskError(f"the section plane at height {plane:.1f} mm (through the gleno-humeral "
                       f"centre) misses the part: its mesh spans heights {lo:.1f} to {hi:.1f} mm "
                       "above the GH centre", field=name)
    return poly


def grid_nodes(polygon, *, spacing_mm: float = 1.0) -> np.ndarray:
    """Nodes (N, 2) of the regular grid of step ``spacing_mm`` inside ``polygon``.

    The grid is aligned to multiples of the spacing (deterministic).

    >>> from shapely.geometry import box
    >>> grid_nodes(box(0.5, 0.5, 3.5, 2.5), spacing_mm=1.0).tolist()
    [[1.0, 1.0], [2.0, 1.0], [3.0, 1.0], [1.0, 2.0], [2.0, 2.0], [3.0, 2.0]]
    """
    if polygon.is_empty:
        return np.zeros((0, 2))
    x0, y0, x1, y1 = polygon.bounds
    xs = np.arange(np.ceil(x0 / spacing_mm), np.floor(x1 / spacing_mm) + 1) * spacing_mm
    ys = np.arange(np.ceil(y0 / spacing_mm), np.floor(y1 / spacing_mm) + 1) * spacing_mm
    X, Y = (g.ravel() for g in np.meshgrid(xs, ys))
    inside = shapely.contains_xy(polygon, X, Y)
    return np.c_[X[inside], Y[inside]]


def into_polygon(points, polygon) -> np.ndarray:
    """Points (n, 2) outside ``polygon`` moved to its nearest boundary point."""
    out = np.asarray(points, dtype=float).copy()
    for k, (x, y) in enumerate(out):
        if not shapely.contains_xy(polygon, x, y):
            q = nearest_points(polygon, Point(x, y))[0]
            out[k] = (q.x, q.y)
    return out


def torus_centres(polygon, n_lines: int, *, spacing_mm: float = 1.0, seed: int = 0,
                  n_init: int = 10, what: str = "section") -> np.ndarray:
    """Torus centres (n_lines, 2): k-means of the grid nodes inside the section (Step I)."""
    nodes = grid_nodes(polygon, spacing_mm=spacing_mm)
    centres, _ = kmeans_centres(nodes, n_lines, seed=seed, n_init=n_init, what=what)
    return into_polygon(centres, polygon)


def torus_radii(torus_z_mm, origin_z_mm) -> np.ndarray:
    """Step II of Section 7.2: ``R = |z_torus - z_origin|`` (humerus frame, mm)."""
    return np.abs(np.asarray(torus_z_mm, float) - np.asarray(origin_z_mm, float))


@dataclass(frozen=True)
class SectionEllipse:
    """Ellipse replacing a bone section: centre (2,), semi-axes along x and y (mm)."""

    center: np.ndarray
    a: float
    b: float
    area: float


def _polygons(geom):
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]


def polygon_moments(geom):
    """Area, centroid (2,) and central second moments (var_x, var_y) of a (multi)polygon.

    Exact (Green's theorem over the rings; holes subtract).
    """
    A = Sx = Sy = Sxx = Syy = 0.0
    for poly in _polygons(geom):
        poly = orient(poly, 1.0)
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords, dtype=float)
            x0, y0 = xy[:-1, 0], xy[:-1, 1]
            x1, y1 = xy[1:, 0], xy[1:, 1]
            cr = x0 * y1 - x1 * y0
            A += cr.sum() / 2.0
            Sx += ((x0 + x1) * cr).sum() / 6.0
            Sy += ((y0 + y1) * cr).sum() / 6.0
            Sxx += ((x0 * x0 + x0 * x1 + x1 * x1) * cr).sum() / 12.0
            Syy += ((y0 * y0 + y0 * y1 + y1 * y1) * cr).sum() / 12.0
    if A <= 0:
        raise MskError("section has no area")
    cx, cy = Sx / A, Sy / A
    return A, np.array([cx, cy]), Sxx / A - cx * cx, Syy / A - cy * cy


def section_ellipse(geom) -> SectionEllipse:
    """Ellipse (axes along x, y) with the area centroid and second moments of ``geom``.

    A filled ellipse with semi-axes a, b has variances a^2/4 and b^2/4, so
    ``a = 2 sqrt(var_x)``, ``b = 2 sqrt(var_y)``.

    >>> from shapely.geometry import box
    >>> e = section_ellipse(box(-3, -1, 3, 1))
    >>> round(e.a ** 2, 6), round(e.b ** 2, 6)   # rectangle: var = w^2 / 12
    (12.0, 1.333333)
    """
    area, c, vx, vy = polygon_moments(geom)
    return SectionEllipse(center=c, a=float(2.0 * np.sqrt(vx)), b=float(2.0 * np.sqrt(vy)),
                          area=float(area))


def bone_section(geom, near_xy=None):
    """The piece of a bone section that contains (or lies nearest to) ``near_xy``; else the largest."""
    polys = _polygons(geom)
    if not polys:
        raise MskError("bone section is empty")
    if near_xy is None:
        return max(polys, key=lambda p: p.area)
    pt = Point(*near_xy)
    return min(polys, key=lambda p: (p.distance(pt), -p.area))
