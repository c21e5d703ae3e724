"""An OpenSim 4.6 model (``.osim`` XML) of a run, written without OpenSim (pure: strings only).

Bodies, frames and units (docs/interpretation.md, "OpenSim round trip"):

* ``ground`` is the thorax; ``scapula`` is welded to it with coincident frames,
  so the scapula frame is the thesis's global frame (origin at the gleno-humeral
  centre, X lateral, Y superior, Z posterior; OpenSim's gravity along -Y);
* ``humerus`` has the thesis's humerus frame (origin at the centre of gravity,
  X lateral, Y posterior, Z distal), the upper arm's mass and inertia about that
  centre (the nested elliptic cylinders of Eqs. 5.33-5.36);
* the joint ``glenohumeral`` is a ``CustomJoint`` at the GH centre whose three
  rotations are those of :mod:`msk_pipeline.export.coordinates` (body-fixed
  Z-Y-X from the rest orientation); lengths in metres, angles in radians.

Every line is a ``DeGrooteFregly2016Muscle`` with a rigid tendon; its path is a
``GeometryPath`` of ``PathPoint`` s (straight, via point), a ``GeometryPath``
with one ``PathWrap`` (obstacle set) or a ``FunctionBasedPath`` whose length is
a ``MultivariatePolynomialFunction`` of the three coordinates (torus).

Numbers are written with ``repr`` of Python floats (shortest round-trip form),
so the same inputs give byte-identical files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from xml.sax.saxutils import escape

import numpy as np

from msk_pipeline.core import hill as hill_model
from msk_pipeline.core.model import A_REST, ShoulderModel
from msk_pipeline.export.coordinates import AXES, COORDINATES

OPENSIM_VERSION = "40600"
#: the muscle class: a rigid-tendon Hill model with contractile, passive and damping elements
MUSCLE = "DeGrooteFregly2016Muscle"
JOINT = "glenohumeral"
#: tendon slack length of the rigid tendon (m): OpenSim needs a positive one; it shortens the
#: fibre by this much against the thesis's L (a shift of 6e-6 in L / L_opt for L_opt = 0.165 m)
TENDON_SLACK_M = 1.0e-6
#: mass of the welded scapula body (kg): it carries no dynamics (welded to ground); OpenSim needs > 0
SCAPULA_MASS_KG = 1.0e-3


def num(x) -> str:
    """A float as OpenSim reads it: shortest round-trip form, no ``-0``.

    >>> num(0.1), num(-0.0), num(2)
    ('0.1', '0', '2')
    """
    v = float(x)
    if v == 0.0:
        return "0"
    if v.is_integer() and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def vec(values) -> str:
    return " ".join(num(v) for v in np.ravel(values))


def body_fixed_xyz(R: np.ndarray) -> np.ndarray:
    """Body-fixed X-Y-Z Euler angles (rad) of a rotation matrix: ``R = Rx(a) Ry(b) Rz(c)``.

    OpenSim's ``orientation`` of frames and wrap objects.

    >>> import numpy as np
    >>> body_fixed_xyz(np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])).round(6).tolist()
    [1.570796, 0.0, 0.0]
    """
    R = np.asarray(R, dtype=float)
    b = np.arcsin(np.clip(R[0, 2], -1.0, 1.0))
    a = np.arctan2(-R[1, 2], R[2, 2])
    c = np.arctan2(-R[0, 1], R[0, 0])
    return np.array([a, b, c]) + 0.0


@dataclass(frozen=True)
class WrapObject:
    """A wrap object fixed to the humerus (humerus frame, m)."""

    kind: str                       # sphere | cylinder | ellipsoid
    name: str
    translation: np.ndarray         # (3,) m
    rotation: np.ndarray            # (3, 3) columns: the object's axes in the humerus frame
    radius: float = float("nan")    # sphere, cylinder
    length: float = float("nan")    # cylinder
    dimensions: np.ndarray | None = None   # ellipsoid semi-axes (3,)
    quadrant: str = "all"


@dataclass(frozen=True)
class LinePath:
    """The exported path of one line."""

    kind: str                                   # geometry | function
    points: tuple = ()                          # ((name, body, (3,) location m), ...)
    wrap: str | None = None                     # wrap object name (obstacle set)
    coefficients: np.ndarray | None = None      # polynomial coefficients (function)
    order: int = 0


@dataclass(frozen=True)
class ModelExport:
    """What goes into the ``.osim`` file."""

    name: str
    model: ShoulderModel
    paths: tuple                                 # one LinePath per line
    coordinate_range_rad: np.ndarray             # (3, 2)
    default_q_rad: np.ndarray                    # (3,)
    gravity_m_s2: float = 9.81
    wraps: tuple = ()
    meshes: dict = field(default_factory=dict)   # body -> [mesh file name]
    description: str = ""


class _X:
    """A tiny indenting XML writer."""

    def __init__(self):
        self.lines: list[str] = []
        self.depth = 0

    def open(self, tag: str, **attrs):
        a = "".join(f' {k}="{escape(str(v))}"' for k, v in attrs.items())
        self.lines.append("\t" * self.depth + f"<{tag}{a}>")
        self.depth += 1

    def close(self, tag: str):
        self.depth -= 1
        self.lines.append("\t" * self.depth + f"</{tag}>")

    def leaf(self, tag: str, text: str, **attrs):
        a = "".join(f' {k}="{escape(str(v))}"' for k, v in attrs.items())
        self.lines.append("\t" * self.depth + f"<{tag}{a}>{escape(str(text))}</{tag}>")

    def empty(self, tag: str):
        self.lines.append("\t" * self.depth + f"<{tag} />")

    def comment(self, text: str):
        self.lines.append("\t" * self.depth + f"<!--{escape(text).replace('--', '- -')}-->")

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"


def _offset_frame(x: _X, name: str, parent: str, translation, orientation):
    x.open("PhysicalOffsetFrame", name=name)
    x.leaf("socket_parent", parent)
    x.leaf("translation", vec(translation))
    x.leaf("orientation", vec(orientation))
    x.close("PhysicalOffsetFrame")


def _meshes(x: _X, body: str, files):
    if not files:
        return
    x.open("attached_geometry")
    for f in files:
        x.open("Mesh", name=f"{body}_{f.rsplit('.', 1)[0]}")
        x.leaf("socket_frame", "..")
        x.leaf("mesh_file", f)
        x.close("Mesh")
    x.close("attached_geometry")


def _wrap(x: _X, w: WrapObject):
    tag = {"sphere": "WrapSphere", "cylinder": "WrapCylinder", "ellipsoid": "WrapEllipsoid"}[w.kind]
    x.open(tag, name=w.name)
    x.leaf("xyz_body_rotation", vec(body_fixed_xyz(w.rotation)))
    x.leaf("translation", vec(w.translation))
    x.leaf("quadrant", w.quadrant)
    if w.kind in ("sphere", "cylinder"):
        x.leaf("radius", num(w.radius))
    if w.kind == "cylinder":
        x.leaf("length", num(w.length))
    if w.kind == "ellipsoid":
        x.leaf("dimensions", vec(w.dimensions))
    x.close(tag)


def _muscle(x: _X, spec: ModelExport, i: int, path: LinePath):
    m = spec.model
    h = m.hill
    d = hill_model.derive(h)
    lid = m.line_ids[i]
    x.open(MUSCLE, name=lid)
    x.leaf("min_control", "0")
    x.leaf("max_control", "1")
    if path.kind == "geometry":
        x.open("GeometryPath", name="path")
        x.open("PathPointSet")
        x.open("objects")
        for name, body, loc in path.points:
            x.open("PathPoint", name=name)
            x.leaf("socket_parent_frame", f"/bodyset/{body}")
            x.leaf("location", vec(loc))
            x.close("PathPoint")
        x.close("objects")
        x.empty("groups")
        x.close("PathPointSet")
        if path.wrap:
            x.open("PathWrapSet")
            x.open("objects")
            x.open("PathWrap", name=f"{lid}_wrap")
            x.leaf("wrap_object", path.wrap)
            x.leaf("method", "hybrid")
            x.close("PathWrap")
            x.close("objects")
            x.empty("groups")
            x.close("PathWrapSet")
        x.close("GeometryPath")
    else:
        x.open("FunctionBasedPath", name="path")
        x.leaf("coordinate_paths", " ".join(f"/jointset/{JOINT}/{c}" for c in COORDINATES))
        x.open("length_function")
        x.open("MultivariatePolynomialFunction")
        x.leaf("coefficients", vec(path.coefficients))
        x.leaf("dimension", str(len(COORDINATES)))
        x.leaf("order", str(int(path.order)))
        x.close("MultivariatePolynomialFunction")
        x.close("length_function")
        x.close("FunctionBasedPath")
    x.leaf("max_isometric_force", num(h.f_max[i]))
    x.leaf("optimal_fiber_length", num(h.l_opt[i]))
    x.leaf("tendon_slack_length", num(TENDON_SLACK_M))
    x.leaf("pennation_angle_at_optimal", "0")
    x.leaf("max_contraction_velocity", num(d.v_max[i] / h.l_opt[i]))
    x.leaf("ignore_tendon_compliance", "true")
    x.leaf("default_activation", "0.01")
    # damping: F_DE = k_DE v = F_max beta v / (v_max): beta = k_DE v_max / F_max (Eq. 8.7)
    x.leaf("fiber_damping", num(d.k_de[i] * d.v_max[i] / h.f_max[i]))
    # the passive element reaches F_max at a fibre strain of PE_max L_ofib / L_opt (Eq. 6.12)
    x.leaf("passive_fiber_strain_at_one_norm_force", num(h.pe_max[i] * h.l_ofib[i] / h.l_opt[i]))
    x.close("DeGrooteFregly2016Muscle")


def model_xml(spec: ModelExport) -> str:
    """The ``.osim`` document of ``spec`` (a string)."""
    m = spec.model
    x = _X()
    x.lines.append('<?xml version="1.0" encoding="UTF-8" ?>')
    x.open("OpenSimDocument", Version=OPENSIM_VERSION)
    x.open("Model", name=spec.name)
    if spec.description:
        x.leaf("credits", spec.description)
    x.leaf("gravity", vec([0.0, -spec.gravity_m_s2, 0.0]))
    x.leaf("length_units", "meters")
    x.leaf("force_units", "N")
    x.open("Ground", name="ground")
    _meshes(x, "thorax", spec.meshes.get("ground", []))
    x.close("Ground")
    x.open("BodySet", name="bodyset")
    x.open("objects")
    # scapula: the global frame, welded to the thorax
    x.open("Body", name="scapula")
    _meshes(x, "scapula", spec.meshes.get("scapula", []))
    x.leaf("mass", num(SCAPULA_MASS_KG))
    x.leaf("mass_center", "0 0 0")
    x.leaf("inertia", vec([1e-6, 1e-6, 1e-6, 0, 0, 0]))
    x.close("Body")
    x.open("Body", name="humerus")
    _meshes(x, "humerus", spec.meshes.get("humerus", []))
    if spec.wraps:
        x.open("WrapObjectSet", name="wrapobjectset")
        x.open("objects")
        for w in spec.wraps:
            _wrap(x, w)
        x.close("objects")
        x.empty("groups")
        x.close("WrapObjectSet")
    inertia = np.asarray(m.segment.inertia_cog, dtype=float)
    x.leaf("mass", num(m.segment.mass))
    x.leaf("mass_center", "0 0 0")
    x.leaf("inertia", vec([inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]))
    x.close("Body")
    x.close("objects")
    x.empty("groups")
    x.close("BodySet")

    x.open("JointSet", name="jointset")
    x.open("objects")
    x.open("WeldJoint", name="thorax_scapula")
    x.leaf("socket_parent_frame", "ground_offset")
    x.leaf("socket_child_frame", "scapula_offset")
    x.open("frames")
    _offset_frame(x, "ground_offset", "/ground", [0, 0, 0], [0, 0, 0])
    _offset_frame(x, "scapula_offset", "/bodyset/scapula", [0, 0, 0], [0, 0, 0])
    x.close("frames")
    x.close("WeldJoint")
    x.open("CustomJoint", name=JOINT)
    x.leaf("socket_parent_frame", "scapula_offset")
    x.leaf("socket_child_frame", "humerus_offset")
    x.open("coordinates")
    for k, c in enumerate(COORDINATES):
        x.open("Coordinate", name=c)
        x.leaf("default_value", num(spec.default_q_rad[k]))
        x.leaf("range", vec(spec.coordinate_range_rad[k]))
        x.leaf("clamped", "false")
        x.close("Coordinate")
    x.close("coordinates")
    x.open("frames")
    _offset_frame(x, "scapula_offset", "/bodyset/scapula", [0, 0, 0], [0, 0, 0])
    # child frame: at the GH centre, aligned with the scapula frame at rest (A_REST^T in the humerus frame)
    _offset_frame(x, "humerus_offset", "/bodyset/humerus", m.gh_h, body_fixed_xyz(A_REST.T))
    x.close("frames")
    x.open("SpatialTransform")
    for k, c in enumerate(COORDINATES):
        x.open("TransformAxis", name=f"rotation{k + 1}")
        x.leaf("coordinates", c)
        x.leaf("axis", vec(AXES[k]))
        x.open("LinearFunction", name="function")
        x.leaf("coefficients", "1 0")
        x.close("LinearFunction")
        x.close("TransformAxis")
    for k, axis in enumerate(((1, 0, 0), (0, 1, 0), (0, 0, 1))):
        x.open("TransformAxis", name=f"translation{k + 1}")
        x.leaf("coordinates", "")
        x.leaf("axis", vec(axis))
        x.close("TransformAxis")
    x.close("SpatialTransform")
    x.close("CustomJoint")
    x.close("objects")
    x.empty("groups")
    x.close("JointSet")

    x.open("ForceSet", name="forceset")
    x.open("objects")
    for i, path in enumerate(spec.paths):
        _muscle(x, spec, i, path)
    x.close("objects")
    x.empty("groups")
    x.close("ForceSet")
    x.close("Model")
    x.close("OpenSimDocument")
    return x.text()


def reserve_name(coordinate: str) -> str:
    return f"reserve_{coordinate}"


def reserves_xml(optimal_force_nm: float = 1.0) -> str:
    """A ``ForceSet`` of one ``CoordinateActuator`` per coordinate (the reserves of StaticOptimization)."""
    x = _X()
    x.lines.append('<?xml version="1.0" encoding="UTF-8" ?>')
    x.open("OpenSimDocument", Version=OPENSIM_VERSION)
    x.open("ForceSet", name="reserves")
    x.open("objects")
    for c in COORDINATES:
        x.open("CoordinateActuator", name=reserve_name(c))
        x.leaf("min_control", "-inf")
        x.leaf("max_control", "inf")
        x.leaf("coordinate", c)
        x.leaf("optimal_force", num(optimal_force_nm))
        x.close("CoordinateActuator")
    x.close("objects")
    x.empty("groups")
    x.close("ForceSet")
    x.close("OpenSimDocument")
    return x.text()


def wrap_objects(obstacles) -> tuple[WrapObject, ...]:
    """OpenSim wrap objects of an obstacle set (:class:`~msk_pipeline.core.obstacle_set.Obstacles`).

    Sphere and ellipsoid map one to one (``quadrant all``: both sides, like the
    project's shorter-way rule); a cylinder's local Z is its axis and its length
    is 1 m (the project's cylinders are infinite).
    """
    out = []
    for j, kind in enumerate(obstacles.kind):
        name = obstacles.names[j] if obstacles.names else f"{kind}{j}"
        if kind == "cylinder":
            z = np.asarray(obstacles.axis_h[j], dtype=float)
            helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
            xax = np.cross(helper, z)
            xax /= np.linalg.norm(xax)
            rot = np.column_stack([xax, np.cross(z, xax), z])
            out.append(WrapObject("cylinder", name, obstacles.centre_h[j], rot, radius=float(obstacles.radius[j]),
                                  length=1.0))
        elif kind == "ellipsoid":
            out.append(WrapObject("ellipsoid", name, obstacles.centre_h[j], obstacles.axes_h[j],
                                  dimensions=np.asarray(obstacles.semi_axes[j])))
        else:
            out.append(WrapObject("sphere", name, obstacles.centre_h[j], np.eye(3), radius=float(obstacles.radius[j])))
    return tuple(out)


def geometry_paths(model: ShoulderModel, path_model: str, obstacles=None) -> tuple[LinePath, ...]:
    """Path points of the straight, via-point and obstacle-set models (origin on the scapula)."""
    out = []
    for i, lid in enumerate(model.line_ids):
        pts = [(f"{lid}_origin", "scapula", model.origin_g[i])]
        wrap = None
        if path_model == "via_point":
            pts.append((f"{lid}_via", "humerus", model.torus_h[i]))
        elif path_model == "obstacle_set":
            j = int(obstacles.line_obstacle[i])
            if j >= 0:
                wrap = obstacles.names[j] if obstacles.names else f"{obstacles.kind[j]}{j}"
        elif path_model != "straight":
            raise ValueError(f"no geometry path for {path_model!r}")
        pts.append((f"{lid}_insertion", "humerus", model.insertion_h[i]))
        out.append(LinePath("geometry", points=tuple(pts), wrap=wrap))
    return tuple(out)
