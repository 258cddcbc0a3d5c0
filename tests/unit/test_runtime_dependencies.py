"""The package as `make run` installs it (`pip install -e .`, no extras) reads every log kind:
every third-party module insproc imports is a runtime dependency, and `insproc run` reads a
ROS 1 bag, a ROS 2 bag folder and a bare .db3 with the test-only packages made unimportable."""

from __future__ import annotations

import ast
import importlib.metadata
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _names(requirements) -> set[str]:
    return {re.sub(r"[-_.]+", "-", re.split(r"[<>=!~;\[ ]", r, maxsplit=1)[0]).lower()
            for r in requirements}


def _project() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]


def test_every_imported_distribution_is_a_runtime_dependency():
    runtime = _names(_project()["dependencies"])
    of_module = importlib.metadata.packages_distributions()
    missing = {}
    for path in (REPO / "insproc").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                tops = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                tops = [node.module.split(".")[0]]
            else:
                continue
            for top in tops:
                # compression (zstd): the standard library's from Python 3.14, backports.zstd before
                if top in sys.stdlib_module_names or top in ("insproc", "compression"):
                    continue
                dists = _names(of_module.get(top, [top]))
                if not dists & runtime:
                    missing.setdefault(top, str(path.relative_to(REPO)))
    assert missing == {}, f"imported but not in [project] dependencies: {missing}"
    assert "rosbags" in runtime


#: run in a child: the test-only distributions' modules cannot be imported
_CHILD = """
import importlib.abc, importlib.machinery, sys
BLOCKED = set(sys.argv[1].split(","))
class Block(importlib.abc.MetaPathFinder):
    # a spec without a loader: importing the module raises ImportError (libraries that
    # only probe for an optional module with find_spec go on)
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            return importlib.machinery.ModuleSpec(name, None)
        return None
for name in list(sys.modules):
    if name.split(".")[0] in BLOCKED:
        del sys.modules[name]
sys.meta_path.insert(0, Block())
from insproc.cli.main import cli
cli(sys.argv[2:], prog_name="insproc")
"""


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    from tests.cli.test_mcap_cli import stationary_log
    from tests.rosbag_helpers import mcap_messages, write_ros1_bag, write_ros2_bag

    root = tmp_path_factory.mktemp("runtime")
    msgs = mcap_messages(stationary_log(root / "log.mcap", seconds=4))
    folder = write_ros2_bag(root / "bagdir", msgs)
    return {"ros1": write_ros1_bag(root / "log.bag", msgs), "ros2": folder,
            "db3": folder / "bagdir.db3"}


@pytest.mark.parametrize("kind", ["ros1", "ros2", "db3"])
def test_run_reads_bags_without_the_test_packages(bags, kind, tmp_path):
    of_module = importlib.metadata.packages_distributions()
    test_only = _names(_project()["optional-dependencies"]["test"]) - \
        _names(_project()["dependencies"])
    blocked = sorted(m for m, dists in of_module.items() if _names(dists) & test_only)
    assert "pytest" in blocked
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-c", _CHILD, ",".join(blocked), "run", str(bags[kind]),
                        "-o", str(out), "--imu-grade", "tactical", "--init-att", "0,0,0",
                        "--no-plots", "--no-smooth", "--json"],
                       capture_output=True, text=True, cwd=REPO, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["epochs"] == 200
