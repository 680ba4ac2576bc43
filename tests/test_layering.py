"""The architecture's dependency rules, read from the source's import statements.

* ``control/`` (the law) imports numpy and the standard library only: no robosuite, MuJoCo or torch.
* ``envs/`` and ``policies/`` never import ``train`` or ``eval``: those depend on them, not the reverse.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(folder: str) -> dict[str, set[str]]:
    """File (relative to the repo) -> the absolute module names its import statements name, at any depth."""
    out = {}
    for path in sorted((ROOT / folder).rglob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module)
        out[str(path.relative_to(ROOT))] = names
    return out


def test_the_scanner_sees_imports_inside_functions(tmp_path, monkeypatch):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text("def f():\n    from impedance_gym.train.run import x\n    import torch\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert imported_modules("pkg") == {"pkg/m.py": {"impedance_gym.train.run", "torch"}}


def test_the_law_imports_numpy_and_the_standard_library_only():
    allowed = set(sys.stdlib_module_names) | {"numpy"}
    for path, names in imported_modules("control").items():
        foreign = {n for n in names if n.split(".")[0] not in allowed and not n.startswith("impedance_gym.control")}
        assert not foreign, f"{path} imports {sorted(foreign)}"


@pytest.mark.parametrize("folder", ["envs", "policies", "control"])
def test_lower_layers_never_import_train_or_eval(folder):
    for path, names in imported_modules(folder).items():
        upward = {n for n in names if n.split(".")[:2] in (["impedance_gym", "train"], ["impedance_gym", "eval"])}
        assert not upward, f"{path} imports {sorted(upward)}"
