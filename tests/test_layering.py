"""The architecture's dependency rules, read from the source's import statements.

* ``control/`` (the law) imports numpy and the standard library only: no robosuite, MuJoCo or torch.
* ``envs/`` and ``policies/`` never import ``train`` or ``eval``: those depend on them, not the reverse; ``envs/``
  never imports ``policies/`` (the scripted baselines live there and read the envs).
* The package's own modules import each other relatively (``from ..control import law``), so that static
  tools (pyright, mypy, jedi) resolve them in a clone, where no ``impedance_gym/`` folder exists.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


PACKAGE_FOLDERS = ("control", "envs", "policies", "train", "eval")


def _package_of(path: Path, root: Path) -> list[str]:
    return ["impedance_gym", *path.relative_to(root).parts[:-1]]


def imported_modules(folder: str, *, absolute_only: bool = False) -> dict[str, set[str]]:
    """File (relative to the repo) -> the module names its import statements name, at any depth.

    Relative imports are resolved against the file's place in the package (``envs/x.py`` is in
    ``impedance_gym.envs``); ``absolute_only`` keeps only the names written absolutely.
    """
    out = {}
    paths = sorted((ROOT / folder).rglob("*.py")) if folder else sorted(ROOT.glob("*.py"))
    for path in paths:
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module)
            elif isinstance(node, ast.ImportFrom) and not absolute_only:
                package = _package_of(path, ROOT)
                base = package[: len(package) - node.level + 1]
                if node.module:
                    names.add(".".join([*base, node.module]))
                else:
                    names.update(".".join([*base, alias.name]) for alias in node.names)
        out[str(path.relative_to(ROOT))] = names
    return out


def test_the_scanner_sees_imports_inside_functions(tmp_path, monkeypatch):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text("def f():\n    from impedance_gym.train.run import x\n    import torch\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert imported_modules("pkg") == {"pkg/m.py": {"impedance_gym.train.run", "torch"}}


def test_the_scanner_resolves_relative_imports(tmp_path, monkeypatch):
    (tmp_path / "envs" / "dynamics").mkdir(parents=True)
    (tmp_path / "envs" / "dynamics" / "m.py").write_text(
        "from ...train import run\nfrom ..feedback import F\nfrom . import pinocchio_model\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert imported_modules("envs") == {
        "envs/dynamics/m.py": {"impedance_gym.train", "impedance_gym.envs.feedback",
                               "impedance_gym.envs.dynamics.pinocchio_model"}
    }  # fmt: skip
    assert imported_modules("envs", absolute_only=True) == {"envs/dynamics/m.py": set()}


@pytest.mark.parametrize("folder", ["", *PACKAGE_FOLDERS])
def test_the_package_imports_itself_relatively(folder):
    for path, names in imported_modules(folder, absolute_only=True).items():
        absolute = {n for n in names if n.split(".")[0] == "impedance_gym"}
        assert not absolute, f"{path} imports {sorted(absolute)} absolutely; use a relative import"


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


def test_envs_never_import_policies():
    for path, names in imported_modules("envs").items():
        upward = {n for n in names if n.split(".")[:2] == ["impedance_gym", "policies"]}
        assert not upward, f"{path} imports {sorted(upward)}"
