"""The package layout holds: each subpackage imports only the layers below it, no module uses
another module's private names, and importing ``ptl_mj`` has no side effect but the GL choice."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "ptl_mj"

# Layers, lowest first. A module may import its own subpackage and any lower layer.
LAYERS = {
    "files": 0, "progress": 0, "rundir": 0, "commands": 0, "provenance": 0, "resources": 0, "typed_config": 0,
    "libraries": 0,
    "physics": 1,
    "osim": 2,  # OpenSim models in: parses, fits and writes MJCF; checks through physics
    "suite": 2,
    "learn": 3, "control": 3,
    "viz": 4,
    "gym": 5,  # renders through viz
    "baselines": 6,
}
TOOLS = 9  # top-level entry modules and tools (bench, demo, train, render, ...): may import anything


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        if "__pycache__" not in path.parts:
            yield path, ".".join(path.relative_to(ROOT).with_suffix("").parts)


def _unit(module: str) -> str:
    """The layer unit of a dotted module name: ``ptl_mj.suite.ptl_arm`` -> ``suite``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _rank(module: str) -> int:
    unit = _unit(module)
    if unit == "__init__":
        return 0
    return LAYERS.get(unit, TOOLS)


def _imports(tree):
    """(imported module, names imported from it, line) for every ptl_mj import, at any depth."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ptl_mj"):
            yield node.module, [a.name for a in node.names], node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ptl_mj"):
                    yield a.name, [], node.lineno


def test_every_import_goes_down_the_layers():
    wrong = []
    for path, module in _modules():
        own, rank = _unit(module), _rank(module)
        for target, names, line in _imports(ast.parse(path.read_text())):
            units = names if target == "ptl_mj" else [_unit(target)]
            for unit in units:
                other = LAYERS.get(unit, TOOLS)
                if unit in ("__init__", own) or rank == TOOLS or other < rank or other == rank == 0:
                    continue
                if module == "ptl_mj.__init__" and target == "ptl_mj.viz" and names == ["gl"]:
                    continue  # the one documented import-time side effect: the GL backend (viz/gl.py)
                wrong.append(f"{module}:{line} imports ptl_mj.{unit} (layer {other}, its own {rank})")
    assert not wrong, "\n".join(wrong)


def test_no_module_uses_another_modules_private_names():
    wrong = []
    for path, module in _modules():
        tree = ast.parse(path.read_text())
        aliases = set()
        for target, names, line in _imports(tree):
            wrong += [f"{module}:{line} imports {target}.{n}" for n in names if n.startswith("_")]
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ptl_mj"):
                aliases |= {a.asname or a.name for a in node.names}
            elif isinstance(node, ast.Import):
                aliases |= {(a.asname or a.name).split(".")[0] for a in node.names if a.name.startswith("ptl_mj")}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                wrong.append(f"{module}:{node.lineno} uses {node.value.id}.{node.attr}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.slow  # a fresh interpreter per module
@pytest.mark.parametrize("module", ["ptl_mj", "ptl_mj.suite", "ptl_mj.learn.episode", "ptl_mj.learn.train"])
def test_import_has_no_side_effect_but_the_gl_choice(module):
    """Importing sets at most MUJOCO_GL/PYOPENGL_PLATFORM and loads no library by hand (ctypes.CDLL)."""
    code = ("import ctypes, os; loaded = []; real = ctypes.CDLL.__init__\n"
            "def spy(self, name, *a, **k): loaded.append(str(name)); real(self, name, *a, **k)\n"
            "ctypes.CDLL.__init__ = spy; env = dict(os.environ)\n"
            f"import {module}\n"
            "print(sorted(k for k in os.environ if os.environ.get(k) != env.get(k)))\n"
            "print([n for n in loaded if 'libmujoco' in n])")
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    changed, loaded = map(ast.literal_eval, done.stdout.splitlines()[:2])
    assert set(changed) <= {"MUJOCO_GL", "PYOPENGL_PLATFORM"}, changed
    assert loaded == [], loaded
