"""Imports inside msk_pipeline point down the layers (docs/architecture.md).

Layers, top to bottom; a module may import from its own layer or any layer below:

7. ``cli``, ``api``: the command line and the three-call library API (entry points);
6. ``pipeline``: the stage table, freshness and the run of several stages;
5. ``stages``: one thin module per stage (reads declared inputs, writes artefacts);
4. ``model``, ``validation``, ``sensitivity``, ``mesh``, ``io``, ``export``, ``testing``: the library
   (they may use each other: the sensitivity study runs the model, mesh repair reads meshes
   through ``io``);
3. ``config``: the typed configs; above the core because ``paths.model`` is checked against
   the core's path-model registry, below everything that reads a run;
2. ``core``: pure computation (no files, no configs);
1. ``errors``, ``resources`` (files shipped in the package): no imports from the package.

Two more rules:

* ``msk_pipeline.testing`` (test oracles and fixtures) is imported by no module of the package
  outside itself; tests, benchmarks and doctests may use it;
* the package's ``__init__`` is the facade: it may import ``api`` lazily, and every module may
  take plain names (``__version__``) from it, but not its submodules through it.

Every import counts, at module level or inside a function (lazy imports are dependencies too),
also under ``if TYPE_CHECKING``.  A new top-level subpackage fails here until it has a layer.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "msk_pipeline"

LAYERS = {
    "cli": 7, "api": 7,
    "pipeline": 6,
    "stages": 5,
    "model": 4, "validation": 4, "sensitivity": 4, "mesh": 4, "io": 4, "export": 4, "testing": 4,
    "config": 3,
    "core": 2,
    "errors": 1, "resources": 1,
}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(name: str) -> bool:
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imported_modules(source: str, name: str, is_package: bool = False) -> list[tuple[int, str]]:
    """``(line, module)`` of every import of msk_pipeline in the module ``name`` whose text is ``source``."""
    package = name if is_package else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:                  # relative: `from ..stages import x`
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source_module = ".".join(base + ([node.module] if node.module else []))
            else:
                source_module = node.module or ""
            for a in node.names:
                # `from msk_pipeline.x import y` imports the module x.y when y is a submodule
                sub = f"{source_module}.{a.name}"
                found.append((node.lineno, sub if is_module(sub) else source_module))
    return sorted((line, m) for line, m in found if m == "msk_pipeline" or m.startswith("msk_pipeline."))


def layer_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def check(name: str, imports: list[tuple[int, str]], where: str) -> list[str]:
    """The imports of module ``name`` that break the layer order, one line each."""
    own = layer_of(name)
    if own not in LAYERS:
        return [f"{where}: '{own}' has no layer; add it to LAYERS and to docs/architecture.md"]
    out = []
    for line, target in imports:
        dep = layer_of(target)
        if dep in ("", own):
            continue                        # plain names from the facade, or its own layer
        at = f"{where}:{line} imports {target}"
        if dep not in LAYERS:
            out.append(f"{at}: '{dep}' has no layer")
        elif dep == "testing":
            out.append(f"{at}: msk_pipeline.testing is for tests, benchmarks and doctests only")
        elif LAYERS[dep] > LAYERS[own]:
            out.append(f"{at}: layer '{own}' ({LAYERS[own]}) may not import the higher layer '{dep}' ({LAYERS[dep]})")
    return out


def violations() -> list[str]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        if name == "msk_pipeline":
            continue                        # the facade (lazy import of api)
        imports = imported_modules(path.read_text(encoding="utf-8"), name, path.name == "__init__.py")
        out += check(name, imports, str(path.relative_to(PACKAGE.parent)))
    return out


def test_every_import_points_down_the_layers():
    found = violations()
    assert not found, ("imports against the layer order cli/api > pipeline > stages > "
                       "{model, validation, sensitivity, mesh, io, export, testing} > config > core > "
                       "{errors, resources} (docs/architecture.md):\n" + "\n".join(found))


def test_the_checker_sees_each_kind_of_violation():
    source = ("from ..stages import simulate\n"          # relative, upwards
              "from msk_pipeline import model\n"         # a submodule through the facade
              "def f():\n    import msk_pipeline.testing.models\n"   # lazy, the test-only package
              "from msk_pipeline import __version__\n"   # a plain name: allowed
              "from msk_pipeline.core.model import A_REST\n"          # own layer: allowed
              "from msk_pipeline.errors import MskError\n")           # below: allowed
    imports = imported_modules(source, "msk_pipeline.core.probe")
    assert [m for _, m in imports] == ["msk_pipeline.stages.simulate", "msk_pipeline.model",
                                       "msk_pipeline.testing.models", "msk_pipeline",
                                       "msk_pipeline.core.model", "msk_pipeline.errors"]
    found = check("msk_pipeline.core.probe", imports, "probe")
    assert [v.split(" imports ")[0] for v in found] == ["probe:1", "probe:2", "probe:4"], found
    assert "testing is for tests" in found[2]
    assert check("msk_pipeline.newlayer.x", [], "x") == ["x: 'newlayer' has no layer; add it to LAYERS "
                                                          "and to docs/architecture.md"]
