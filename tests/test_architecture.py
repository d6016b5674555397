"""The dependency rule of the README's architecture section, read from the code's own imports
(every ``import`` and ``from ... import`` statement, at module level or inside functions)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import openmoo

ROOT = Path(openmoo.__file__).parent

# package (a top-level module or subpackage of openmoo) -> the openmoo packages it may import
ALLOWED = {
    "action": set(),
    "argtypes": set(),
    "camera": set(),
    "instruction": set(),
    "mask": set(),
    "video": {"mask"},
    "text": set(),
    "checkpoint": set(),
    "parallel": set(),
    "hardware": set(),
    "catalog": {"instruction"},
    "freeform": {"instruction", "text"},
    "catalog_nouns": {"catalog", "freeform", "instruction"},
    "sim": {"action", "camera", "instruction", "catalog"},
    "policy": {"action", "camera", "instruction", "mask", "text", "checkpoint"},
    "detect": {"instruction", "text", "checkpoint", "mask", "hardware"},
    "detect.training": {"argtypes", "detect", "hardware", "instruction", "text", "checkpoint", "mask", "catalog", "sim"},
    "pointing": {"camera", "mask", "sim"},
    "episode": {"action", "instruction", "mask", "video", "sim", "detect", "policy", "pointing", "spatial"},
    "data": {"action", "instruction", "catalog", "sim", "episode", "mask", "parallel"},
    "windows": {"data", "instruction", "mask", "detect", "policy", "text"},
    "reports": set(),
    "train": {"argtypes", "checkpoint", "data", "policy", "windows", "reports", "instruction", "text"},
    "pretrain": {"argtypes", "checkpoint", "data", "detect", "episode", "mask", "parallel", "policy", "sim", "text", "train"},
    "evaluate": {"catalog", "checkpoint", "episode", "reports", "sim", "policy", "parallel"},
    "spatial": {"camera"},
    "spatial_scenes": {"catalog", "sim", "freeform", "detect", "episode", "spatial"},
    "run": {"catalog", "catalog_nouns", "episode", "freeform", "instruction", "sim", "video", "spatial_scenes"},
    "eval_instructions": {"catalog", "catalog_nouns", "episode", "evaluate", "freeform", "instruction", "mask", "parallel", "reports", "run", "sim",
                          "spatial_scenes"},
    "bench_expert": {"episode", "sim"},
    "serve": {"argtypes", "catalog", "catalog_nouns", "episode", "freeform", "instruction", "policy", "run", "sim", "video"},
    "cli": None,  # the command line may compose anything
}
# third-party modules a package must not load (the policy and the runtime detectors run without a simulator)
FORBIDDEN_THIRD_PARTY = {"policy": {"mujoco", "gymnasium"}, "detect": {"mujoco", "gymnasium"}, "mask": {"mujoco", "torch"},
                         "instruction": {"mujoco", "torch"}, "action": {"mujoco", "torch"},
                         "freeform": {"mujoco", "torch", "gymnasium"}, "spatial": {"mujoco", "torch", "gymnasium"}}


def _package(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[:2] == ("detect", "training"):
        return "detect.training"
    return parts[0]


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            if node.module == "openmoo":  # from openmoo import action
                names |= {f"openmoo.{a.name}" for a in node.names}
    return names


def _openmoo_package(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "openmoo" or len(parts) == 1:
        return None
    if parts[1:3] == ["detect", "training"]:
        return "detect.training"
    return parts[1]


MODULES = sorted(p for p in ROOT.rglob("*.py") if p.name != "__init__.py" or p.parent != ROOT)


def test_every_package_has_a_rule():
    assert {_package(p) for p in MODULES} <= set(ALLOWED)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_one_way(path):
    pkg = _package(path)
    allowed = ALLOWED[pkg]
    for module in _imports(path):
        target = _openmoo_package(module)
        assert target != "cli", f"{path}: nothing imports the command line"
        if target is not None and allowed is not None and target != pkg:
            assert target in allowed, f"{path} ({pkg}) imports {module}; {pkg} may import {sorted(allowed)}"
        top = module.split(".")[0]
        assert top not in FORBIDDEN_THIRD_PARTY.get(pkg, set()), f"{path} ({pkg}) imports {top}"


@pytest.mark.parametrize("package", ["openmoo.policy", "openmoo.detect", "openmoo.mask", "openmoo.action"])
def test_package_imports_without_the_simulator(package):
    code = f"import sys, {package}; print(sorted(m for m in ('mujoco', 'gymnasium', 'openmoo.sim') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", f"import {package} loaded {out}"
