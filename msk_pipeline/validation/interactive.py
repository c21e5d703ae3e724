"""The report's interactive 3-D view: bones and muscle paths with a pose slider (plotly).

:func:`pose_view` turns ``paths.npz`` (points per frame, global frame, m) and the bone meshes of a
mesh subject (global frame, m, rest pose) into a plotly figure: the bones decimated, one line per
muscle line coloured by part, and a slider over a subset of the frames (every ``every``-th, plus the
last) that moves the humerus and the paths.  :func:`view_html` gives the ``<div>`` and the scripts
that draw it, with plotly.js in it once (compressed), so the report stays one file that works offline.

plotly is a dependency of the package; without it :func:`view_html` returns None and the report says so.
"""

from __future__ import annotations

import base64
import gzip
from collections.abc import Mapping

import numpy as np

from msk_pipeline.core.model import A_REST
from msk_pipeline.io.atomic import sha256_bytes
from msk_pipeline.io.cache import BytesStore

#: faces kept per bone (decimated for the view; the checks use the full meshes)
MAX_FACES = 1500
#: id of the view's <div> in the report
DIV_ID = "pose-view"
#: colours of the deltoid parts (Okabe-Ito), others grey
PART_COLOURS = {"AC": "#D55E00", "CL": "#0072B2", "SC": "#009E73"}
BONE_COLOUR = "#d9d0c1"


def _decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    if len(faces) <= max_faces:
        return vertices, faces
    import fast_simplification

    return fast_simplification.simplify(vertices, faces, target_reduction=1.0 - max_faces / len(faces))


def frames_shown(n_frames: int, every: int) -> list[int]:
    """The frames on the slider: every ``every``-th and the last.

    >>> frames_shown(12, 5)
    [0, 5, 10, 11]
    >>> frames_shown(1, 5)
    [0]
    """
    shown = list(range(0, n_frames, max(int(every), 1)))
    return shown if shown[-1] == n_frames - 1 else [*shown, n_frames - 1]


def _line_xyz(points_mm: np.ndarray) -> dict[str, np.ndarray]:
    return {"x": points_mm[:, 0].astype(np.float32), "y": points_mm[:, 1].astype(np.float32),
            "z": points_mm[:, 2].astype(np.float32)}


def pose_view(paths: Mapping[str, np.ndarray], bones: Mapping | None = None, *, every: int = 5,
              max_faces: int = MAX_FACES):
    """A plotly figure of the bones and the muscle paths with a slider over the poses (mm, global frame).

    ``paths``: ``points_m`` (F, n, K, 3), ``angles_deg`` (F,), ``line_ids``, ``parts`` and, to move the
    humerus, ``rotation`` (F, 3, 3; the humerus orientation, as written by ``simulate``).  ``bones``:
    name -> mesh (``vertices``, ``faces``; global frame, m, rest pose), or None for a tables subject.
    Without ``rotation`` the humerus is left out (it could not follow the paths).
    """
    import plotly.graph_objects as go

    points = np.asarray(paths["points_m"], float) * 1e3
    angles = np.asarray(paths["angles_deg"], float)
    line_ids = [str(s) for s in paths["line_ids"]]
    parts = [str(s) for s in paths["parts"]]
    rotation = paths.get("rotation")
    shown = frames_shown(len(angles), every)
    static, moving_bone = [], None
    for name, mesh in (bones or {}).items():
        v, f = _decimate(np.asarray(mesh.vertices, float) * 1e3, np.asarray(mesh.faces), max_faces)
        v, f = v.astype(np.float32), f.astype(np.int32)
        if name == "humerus":
            if rotation is not None:
                moving_bone = (v, f)
            continue
        static.append(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2], name=name,
                                color=BONE_COLOUR, opacity=0.55, hoverinfo="name", showlegend=True,
                                flatshading=True))

    def moving(i: int, first: bool = False) -> list:
        """The humerus and the lines at frame i (the frames carry coordinates only)."""
        traces = []
        if moving_bone is not None:
            v, f = moving_bone
            # rest pose -> frame i about the gleno-humeral centre (the global origin)
            w = v @ (np.asarray(rotation)[i] @ A_REST.T).T
            style = {"i": f[:, 0], "j": f[:, 1], "k": f[:, 2], "name": "humerus", "color": BONE_COLOUR,
                     "opacity": 0.55, "hoverinfo": "name", "flatshading": True, "showlegend": True} if first else {}
            traces.append(go.Mesh3d(**_line_xyz(w), **style))
        seen: set[str] = set()
        for n, (line, part) in enumerate(zip(line_ids, parts, strict=True)):
            style = {"mode": "lines", "name": part, "legendgroup": part, "showlegend": part not in seen,
                     "hovertext": line, "hoverinfo": "text",
                     "line": {"color": PART_COLOURS.get(part, "#777777"), "width": 4}} if first else {}
            traces.append(go.Scatter3d(**_line_xyz(points[i, n]), **style))
            seen.add(part)
        return traces

    first = moving(shown[0], first=True)
    index = list(range(len(static), len(static) + len(first)))
    fig = go.Figure(data=[*static, *first],
                    frames=[go.Frame(name=f"{angles[i]:g}", data=moving(i), traces=index) for i in shown])
    lo, hi = np.nanmin(points, axis=(0, 1, 2)), np.nanmax(points, axis=(0, 1, 2))
    for trace in static:
        lo = np.minimum(lo, [min(trace.x), min(trace.y), min(trace.z)])
        hi = np.maximum(hi, [max(trace.x), max(trace.y), max(trace.z)])
    centre, half = (lo + hi) / 2, float(np.max(hi - lo)) / 2 * 1.05
    axes = {f"{a}axis": {"title": {"text": f"{a} (mm)"}, "range": [float(c - half), float(c + half)]}
            for a, c in zip("xyz", centre, strict=True)}
    fig.update_layout(
        height=640, margin={"l": 0, "r": 0, "t": 30, "b": 0}, template="plotly_white",
        title={"text": "Bones and muscle paths (global frame, mm): drag to rotate, slider for the pose"},
        # global frame: x lateral, y superior, z posterior; seen from antero-lateral, y up
        scene={**axes, "aspectmode": "cube",
               "camera": {"up": {"x": 0, "y": 1, "z": 0}, "eye": {"x": 1.5, "y": 0.5, "z": -1.5}}},
        legend={"x": 0.0, "y": 1.0},
        sliders=[{"active": 0, "currentvalue": {"prefix": "elevation (deg): "}, "pad": {"t": 10},
                  "steps": [{"label": f"{angles[i]:g}", "method": "animate",
                             "args": [[f"{angles[i]:g}"], {"mode": "immediate", "frame": {"duration": 0,
                                      "redraw": True}, "transition": {"duration": 0}}]} for i in shown]}])
    return fig


#: unpacks plotly.js (gzip, base64) in the browser, runs it, then draws the figure of the JSON block
LOADER = """<script>(function () {
  var view = document.getElementById("%(div)s");
  if (!("DecompressionStream" in window)) {
    view.textContent = "This browser cannot unpack the 3-D view (it needs DecompressionStream).";
    return;
  }
  var packed = atob(document.getElementById("%(div)s-plotlyjs").textContent.trim());
  var bytes = new Uint8Array(packed.length);
  for (var i = 0; i < packed.length; i++) { bytes[i] = packed.charCodeAt(i); }
  var code = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
  new Response(code).text().then(function (js) {
    var s = document.createElement("script");
    s.textContent = js;
    document.head.appendChild(s);
    var fig = JSON.parse(document.getElementById("%(div)s-figure").textContent);
    fig.config = {displaylogo: false, responsive: true};
    return Plotly.newPlot(view, fig);
  }).catch(function (e) { view.textContent = "3-D view not drawn: " + e; console.error(e); });
})();</script>"""


def _packed(js: str, cache: BytesStore | None) -> bytes:
    """plotly.js gzip-compressed (level 9, no time stamp) and base64-encoded, kept in ``cache`` under the
    sha256 of the script (a second run of the same plotly does not compress it again)."""
    data = js.encode("utf-8")
    key = "plotlyjs-" + sha256_bytes(data)
    if cache is not None and (packed := cache.get(key)) is not None:
        return packed
    packed = base64.b64encode(gzip.compress(data, compresslevel=9, mtime=0))
    if cache is not None:
        cache.put(key, packed)
    return packed


def view_html(paths: Mapping[str, np.ndarray] | None, bones: Mapping | None = None, *,
              every: int = 5, cache: BytesStore | None = None) -> tuple[str | None, str]:
    """The view as an HTML fragment and a caption, or ``(None, reason)`` without paths or plotly.

    The fragment holds plotly.js once, gzip-compressed and base64-encoded (1.9 MB instead of 4.8 MB),
    the figure as JSON and a loader that unpacks plotly.js in the browser (``DecompressionStream``)
    and draws the figure: nothing is fetched, the report works offline.  ``cache`` (get and put
    bytes by key: ``msk_pipeline.io.cache.ValueCache``) keeps the packed plotly.js between runs.
    """
    if paths is None or "points_m" not in paths:
        return None, "no paths.npz: the interactive 3-D view is not drawn"
    try:
        import plotly.io as pio
        from plotly.offline import get_plotlyjs
    except ImportError:
        return None, "plotly not installed (pip install plotly): the interactive 3-D view is not drawn"
    fig = pose_view(paths, bones, every=every)
    packed = _packed(get_plotlyjs(), cache)
    figure = pio.to_json(fig, validate=False).replace("</", "<\\/")      # no "</script>" inside the block
    html = (f'<div id="{DIV_ID}" style="height:{fig.layout.height}px"></div>\n'
            f'<script type="application/octet-stream" id="{DIV_ID}-plotlyjs">{packed.decode("ascii")}</script>\n'
            f'<script type="application/json" id="{DIV_ID}-figure">{figure}</script>\n'
            + LOADER % {"div": DIV_ID})
    return html, (f"{len(fig.frames)} poses of {len(paths['angles_deg'])} frames on the slider (every {every}th "
                  "and the last); drag to rotate, scroll to zoom.")
