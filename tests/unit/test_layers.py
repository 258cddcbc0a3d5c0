"""The layering of design.md, enforced: each module imports only from its own or lower layers.

Also: click only in cli, polars only in io, numba only in the compiled layers.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "insproc"

LAYERS = {
    "insproc.errors": 0,
    "insproc": 0,
    "insproc.units": 1, "insproc.earth": 1, "insproc.attitude": 1, "insproc.kalman": 1,
    "insproc.geomagnetic": 1,
    "insproc.stats": 1,
    "insproc.timeseries": 2, "insproc.sensors": 2,
    "insproc.nav": 3,
    "insproc.estimation": 4, "insproc.integrity": 4,
    "insproc.report": 5,
    "insproc.pipeline": 6,
    "insproc.io": 7,
    "insproc.cli": 8,
}
ONLY_IN = {"click": ("insproc.cli",), "polars": ("insproc.io",), "pygeomag": ("insproc.geomagnetic",),
           # earth marks its scalar functions register_jitable (callable from kernels)
           "numba": ("insproc.nav", "insproc.estimation", "insproc.sensors", "insproc.earth")}


def layer_of(module: str) -> int:
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        name = ".".join(parts[:n])
        if name in LAYERS:
            return LAYERS[name]
    raise KeyError(module)


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path


def imports_of(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


@pytest.mark.parametrize("module,path", list(modules()), ids=lambda v: str(v))
def test_module_respects_the_layers(module, path):
    own = layer_of(module)
    for imported in imports_of(path):
        top = imported.split(".")[0]
        if top == "insproc":
            assert layer_of(imported) <= own, f"{module} (layer {own}) imports {imported}"
        elif top in ONLY_IN:
            assert module.startswith(ONLY_IN[top]), f"{module} imports {top}"
