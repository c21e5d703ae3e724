"""Fuzzing the config loader: random and mutated YAML documents either load or raise the
one-line :class:`ConfigError`; nothing else escapes.

Mutations of a valid run config and of the thesis subject: delete a key, change a value's
type (None, bools, ints, floats with nan/inf, text, lists, mappings), add or rename keys,
then insert garbage bytes into the YAML text.  Plus free text and raw bytes.  Every test counts
its examples and asserts the count (printed as ``FUZZ <name> examples=<n>``; run with -s).
"""

from __future__ import annotations

import copy
import tempfile
from pathlib import Path

import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from msk_pipeline.config.load import load_run_config, load_subject  # noqa: E402
from msk_pipeline.errors import ConfigError  # noqa: E402
from tests.test_cli import SUBJECT, TINY_MOVEMENT  # noqa: E402

FUZZ = settings(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

values = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-10**12, max_value=10**12)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12)
    | st.sampled_from(["a\x00b", "x" * 5000, "../" * 40, "/", ".", "..", "~", "-1", "1e400", "10 mm", "nan"]),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=8), children, max_size=3),
    max_leaves=6)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _parent(doc, path):
    node = doc
    for key in path[:-1]:
        node = node[key]
    return node


@st.composite
def mutated(draw, base: dict):
    """``base`` after 1-3 random mutations, as YAML bytes (sometimes with garbage inserted)."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(doc, path)
        op = draw(st.sampled_from(["delete", "replace", "add_key", "rename"]))
        key = path[-1]
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = draw(values)
        elif op == "add_key" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=10))] = draw(values)
        elif op == "rename" and isinstance(parent, dict):
            new = draw(st.sampled_from([str(key) + "_mm", str(key)[:-1], str(key).upper(), str(key) + "x"]))
            parent[new] = parent.pop(key)
    text = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).encode("utf-8")
    if draw(st.booleans()):
        pos = draw(st.integers(min_value=0, max_value=len(text)))
        text = text[:pos] + draw(st.binary(min_size=1, max_size=6)) + text[pos:]
    return text


def _check_one_line(exc: ConfigError, path: Path) -> None:
    line = str(exc)
    assert "\n" not in line and "\r" not in line
    assert line.startswith(str(path)) or line.startswith(str(path.resolve()))


def _fuzz(strategy, load, max_examples: int, name: str, *, tmp: Path):
    """Run ``load`` on every example; returns (examples, loaded, refused)."""
    counts = {"examples": 0, "loaded": 0, "refused": 0}
    target = tmp / "fuzz.yaml"

    @settings(FUZZ, max_examples=max_examples)
    @given(strategy)
    def inner(data: bytes):
        counts["examples"] += 1
        target.write_bytes(data)
        try:
            load(target)
        except ConfigError as exc:
            counts["refused"] += 1
            _check_one_line(exc, target)
        else:
            counts["loaded"] += 1

    inner()
    print(f"FUZZ {name} examples={counts['examples']} loaded={counts['loaded']} refused={counts['refused']}")
    return counts


@pytest.fixture(scope="module")
def fuzz_dir():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


def test_fuzz_mutated_run_config(fuzz_dir):
    subject = fuzz_dir / "subject.yaml"
    subject.write_bytes(SUBJECT.read_bytes())
    base = {"name": "fuzz", "subject": "subject.yaml", "movement": dict(TINY_MOVEMENT),
            "paths": {"model": "torus", "bulging": True, "bone_correction": True, "arc_points": 16},
            "dynamics": {"gravity_m_s2": 9.81, "cost_exponent": 3, "enforce": "all"},
            "moment_arms": {"polynomial_order": 4, "fd_step_deg": 0.05},
            "output": {"root": "out", "reports": "rep"}, "seed": 0}
    counts = _fuzz(mutated(base), load_run_config, 500, "run_config", tmp=fuzz_dir)
    assert counts["examples"] >= 400
    assert counts["refused"] > 0 and counts["loaded"] > 0     # the fuzzer reaches both outcomes


def test_fuzz_mutated_subject(fuzz_dir):
    base = yaml.safe_load(SUBJECT.read_text())
    counts = _fuzz(mutated(base), load_subject, 300, "subject", tmp=fuzz_dir)
    assert counts["examples"] >= 250
    assert counts["refused"] > 0 and counts["loaded"] > 0


def test_fuzz_free_text_and_bytes(fuzz_dir):
    text = st.text(max_size=200).map(lambda s: s.encode("utf-8", "surrogatepass"))
    yamlish = st.lists(st.sampled_from(["name: t", "subject: s.yaml", "movement:", "  kind: abduction", "- x",
                                        "{", "}", "[", "]", ":", "&a x", "*a", "!!python/object:os.system",
                                        "\t", "'", '"', "? k", "--- ", "...", "%YAML 1.2", "key: [1, 2",
                                        "a: !!binary AAA=", "<<: *a"]), max_size=12).map(
        lambda parts: "\n".join(parts).encode("utf-8"))
    counts = _fuzz(text | yamlish | st.binary(max_size=200), load_run_config, 400, "free_text", tmp=fuzz_dir)
    assert counts["examples"] >= 300
