"""The validate stage's content-keyed values (io.cache.ValueCache): what comes from the cache is what
would be computed, and a changed input is computed again."""

from __future__ import annotations

import os
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import trimesh

from msk_pipeline.core.kinematics import movement_kinematics
from msk_pipeline.io.cache import ValueCache, content_key
from msk_pipeline.mesh.queries import contains, keep_inside_grid
from msk_pipeline.testing.figure_inputs import synthetic_bones
from msk_pipeline.validation import anatomy as A
from msk_pipeline.validation import figures as F
from tests.conftest import CONFIGS


class DictStore:
    """A store in memory that counts what it gives back."""

    def __init__(self):
        self.data: dict[str, bytes] = {}
        self.hits = 0

    def get(self, key):
        if key in self.data:
            self.hits += 1
        return self.data.get(key)

    def put(self, key, data):
        self.data[key] = data


def test_content_key_tells_types_shapes_and_values_apart():
    a = np.arange(6, dtype=float)
    assert content_key(a, {"x": 1, "y": [None, True]}) == content_key(a.copy(), {"y": [None, True], "x": 1})
    different = [a.reshape(2, 3), a.astype(np.float32), a + 1e-15 * (a == 5), "1", 1.0, True, -0.0, (1,), b"1"]
    keys = {content_key(x) for x in [a, 1, 0.0, *different]}
    assert len(keys) == 2 + len(different) + 1
    with pytest.raises(TypeError):
        content_key(object())


def test_value_cache_keeps_bytes_and_ignores_a_damaged_or_linked_entry(tmp_path):
    cache = ValueCache(tmp_path, "validate")
    assert cache.get("k") is None
    cache.put("k", b"one\ntwo")
    assert ValueCache(tmp_path, "validate").get("k") == b"one\ntwo"
    path = tmp_path / ".msk_cache" / "validate" / "k"
    path.write_bytes(path.read_bytes()[:-1] + b"X")                  # bytes no longer match their sha256
    assert cache.get("k") is None
    cache.put("k", b"three")
    assert cache.get("k") == b"three"
    cache.put("../out", b"x")                                       # a key is a file name, not a path
    assert not (tmp_path / ".msk_cache" / "out").exists()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    os.symlink(elsewhere, tmp_path / ".msk_cache" / "linked")
    linked = ValueCache(tmp_path, "linked")
    linked.put("k", b"x")
    assert linked.get("k") is None and not any(elsewhere.iterdir())


def test_an_inside_grid_from_the_store_answers_as_the_built_one():
    store = DictStore()
    ball = trimesh.creation.icosphere(3, radius=0.02)
    assert keep_inside_grid(ball, store, "code") is False            # built, then kept
    again = trimesh.Trimesh(ball.vertices.copy(), ball.faces.copy(), process=False)
    assert keep_inside_grid(again, store, "code") is True            # the same mesh: from the store
    cloud = np.random.default_rng(0).uniform(-0.025, 0.025, (4000, 3))
    assert np.array_equal(contains(again, cloud), ball.contains(cloud))
    moved = trimesh.Trimesh(ball.vertices * 1.1, ball.faces.copy(), process=False)
    assert keep_inside_grid(moved, store, "code") is False           # another mesh, another key
    assert keep_inside_grid(again, store, "other code") is False     # other code, another key
    assert np.array_equal(contains(moved, cloud), moved.contains(cloud))


def _subject():
    """Synthetic bones, a box envelope per part and two lines through them over an abduction."""
    bones = synthetic_bones()
    envelopes = {"AC": trimesh.creation.box([0.06, 0.06, 0.06]), "SC": trimesh.creation.box([0.05, 0.08, 0.05])}
    envelopes["SC"].apply_translation([-0.02, 0.0, 0.03])
    kin = movement_kinematics("abduction", stop_deg=60, step_deg=10)
    line = np.array([[[0.03, 0.05, 0.0], [0.03, 0.0, 0.0], [0.005, -0.08, 0.0]],
                     [[-0.04, 0.04, 0.05], [0.0, -0.02, 0.02], [0.0, -0.09, 0.01]]])
    points = np.stack([line @ R.T for R in kin.rotation])           # the lines move with the humerus
    paths = {"line_ids": np.array(["AC1", "SC1"]), "parts": np.array(["AC", "SC"]), "points_m": points,
             "rotation": kin.rotation, "angles_deg": kin.angles_deg}
    region = SimpleNamespace(min_mm=(None, 0.0, None), max_mm=(None, None, None))
    spec = {p: SimpleNamespace(origin=SimpleNamespace(bone="scapula", region=region, region_name="upper"),
                               insertion=SimpleNamespace(bone="humerus", region=None, region_name=None))
            for p in ("AC", "SC")}
    return paths, bones, envelopes, spec


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        pd.testing.assert_frame_equal(a[name], b[name], check_exact=True)
        assert list(a[name].dtypes) == list(b[name].dtypes)


def test_anatomical_checks_from_the_store_are_the_fresh_ones():
    paths, bones, envelopes, spec = _subject()
    fresh = A.anatomical_checks(paths, bones, envelopes, np.eye(4), spec)
    assert (fresh["anatomy_penetration"]["inside_length_mm"] > 0).any()
    assert fresh["anatomy_attachments"]["in_region"].map(type).isin([bool, type(None)]).all()
    store = DictStore()
    cold = A.anatomical_checks(paths, *_subject()[1:3], np.eye(4), spec, store=store)
    assert store.hits == 0 and len(store.data) == 1 + len(bones) + len(envelopes)
    warm = A.anatomical_checks(paths, *_subject()[1:3], np.eye(4), spec, store=store)
    assert store.hits == 1 + len(bones)                 # the rest-pose tables and the bones' grids
    _same(fresh, cold)
    _same(fresh, warm)
    # another rest pose (a line's origin moved): computed again, the answer of the new input
    moved = {**paths, "points_m": paths["points_m"].copy()}
    moved["points_m"][0, 0, 0] += [0.0, -0.01, 0.0]
    again = A.anatomical_checks(moved, *_subject()[1:3], np.eye(4), spec, store=store)
    _same(again, A.anatomical_checks(moved, *_subject()[1:3], np.eye(4), spec))
    assert not again["anatomy_envelope"].equals(fresh["anatomy_envelope"])
    # another region of the subject file: computed again
    spec["AC"].origin.region = SimpleNamespace(min_mm=(None, 100.0, None), max_mm=(None, None, None))
    region = A.anatomical_checks(paths, *_subject()[1:3], np.eye(4), spec, store=store)
    assert not region["anatomy_attachments"].equals(fresh["anatomy_attachments"])
    _same(region, A.anatomical_checks(paths, *_subject()[1:3], np.eye(4), spec))


def _model_figures():
    from msk_pipeline.config.load import load_run_config
    from msk_pipeline.model.build import build_model

    model = build_model(load_run_config(CONFIGS / "thesis_abduction.yaml"))
    inputs = F.FigureInputs(pd.DataFrame(columns=["movement", "quantity"]), pd.DataFrame(), model=model)
    return inputs, [e for e in F.CATALOGUE if e.depends is not None]


def test_model_figures_from_the_store_are_the_drawn_ones():
    inputs, entries = _model_figures()
    assert {e.name for e in entries} == {"fig7_13_torus_cross_section", "fig8_5_attachments"}
    views = F._Views()
    fresh = [F._figure(e, inputs, views, "abduction", ("png", "svg")) for e in entries]
    store = DictStore()
    cold = [F._figure(e, inputs, views, "abduction", ("png", "svg"), store) for e in entries]
    warm = [F._figure(e, inputs, views, "flexion", ("png", "svg"), store) for e in entries]
    assert store.hits == len(entries)                   # drawn from the model alone: the same for flexion
    for f, c, w in zip(fresh, cold, warm, strict=True):
        assert f == c == w and f.png[:8] == b"\x89PNG\r\n\x1a\n" and f.svg
    # a torus centre moved: drawn again, as it is drawn without the store
    inputs.model.torus_h[0] += [0.004, 0.0, 0.0]
    inputs.model.origin_g[0] += [0.004, 0.0, 0.0]
    moved = [F._figure(e, inputs, views, "abduction", ("png", "svg"), store) for e in entries]
    assert store.hits == len(entries)
    for f, m, e in zip(fresh, moved, entries, strict=True):
        assert m.png != f.png and m == F._figure(e, inputs, views, "abduction", ("png", "svg"))


def test_packed_plotlyjs_from_the_store_is_the_compressed_script():
    import base64
    import gzip

    from msk_pipeline.validation.interactive import _packed

    store = DictStore()
    js = "var plotly = 1;" * 1000
    fresh = _packed(js, None)
    assert gzip.decompress(base64.b64decode(fresh)).decode() == js
    assert _packed(js, store) == fresh and store.hits == 0
    assert _packed(js, store) == fresh and store.hits == 1
    assert _packed(js + " ", store) != fresh                         # another script, another key
