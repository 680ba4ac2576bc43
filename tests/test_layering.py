"""The architecture's dependency rules, read from the source's import statements.

* ``control/`` (the law) imports numpy and the standard library only: no robosuite, MuJoCo or torch.
* ``envs/`` and ``policies/`` never import ``train`` or ``eval``: those depend on them, not the reverse; ``envs/``
  never imports ``policies/`` (the scripted baselines live there and read the envs).
* The package's own modules import each other relatively (``from ..control import law``), so that static
  tools (pyright, mypy, jedi) resolve them in a clone, where no ``impedance_gym/`` folder exists.
* ``eval/``'s import graph (imports at module level and inside functions alike) has no cycle among its files and
  none among its subpackages (the layers of ``eval/__init__.py``), and ``eval/`` never imports ``cli``.
* No module imports a private name (``_x``) of another package.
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


def imported_modules(folder: str, *, absolute_only: bool = False, members: bool = False) -> dict[str, set[str]]:
    """File (relative to the repo) -> the module names its import statements name, at any depth.

    Relative imports are resolved against the file's place in the package (``envs/x.py`` is in
    ``impedance_gym.envs``); ``absolute_only`` keeps only the names written absolutely. With ``members``,
    ``from m import x`` also gives ``m.x`` (x may be a submodule: ``from ..report import plots``).
    """
    out = {}
    paths = sorted((ROOT / folder).rglob("*.py")) if folder else sorted(ROOT.glob("*.py"))
    for path in paths:
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
                continue
            if not isinstance(node, ast.ImportFrom) or (node.level and absolute_only):
                continue
            if node.level == 0:
                module = node.module
            else:
                package = _package_of(path, ROOT)
                module = ".".join([*package[: len(package) - node.level + 1], *([node.module] if node.module else [])])
            if node.module:
                names.add(module)
            if members or not node.module:
                names.update(f"{module}.{alias.name}" for alias in node.names)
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


# -- eval/: subpackages that import one way ------------------------------------------------------------------


def _eval_file_of(name: str, root: Path) -> str | None:
    """The eval file (relative to the repo) a dotted module name lands in, or None outside eval/: the longest
    prefix of ``name`` that is a module or a package (``impedance_gym.eval.oracle.Grid`` -> eval/oracle/__init__.py)."""
    parts = name.split(".")
    if parts[:2] != ["impedance_gym", "eval"]:
        return None
    for end in range(len(parts), 1, -1):
        base = root.joinpath(*parts[1:end])
        for path in (base.with_suffix(".py"), base / "__init__.py"):
            if path.is_file():
                return str(path.relative_to(root))
    return None


def eval_import_graph(root: Path | None = None) -> dict[str, set[str]]:
    """eval file -> the eval files it imports, at module level or inside functions (relative to the repo)."""
    root = root or ROOT
    graph = {}
    for path, names in imported_modules("eval", members=True).items():
        targets = {_eval_file_of(name, root) for name in names}
        graph[path] = {t for t in targets if t is not None and t != path}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of ``graph`` as [a, b, ..., a], or [] when it has none (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                return [*path[path.index(target) :], target]
            if target not in state and (found := visit(target)):
                return found
        path.pop()
        state[node] = 2
        return []

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return []


def _unit_of(path: str) -> str:
    """A file's part of eval: its subpackage (eval/oracle/run.py -> "oracle") or, at eval's root, its module."""
    parts = Path(path).parts
    return parts[1] if len(parts) > 2 else Path(parts[1]).stem


def test_the_cycle_finder_finds_a_cycle_and_only_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


def test_the_eval_graph_resolves_packages_and_names(tmp_path, monkeypatch):
    (tmp_path / "eval" / "oracle").mkdir(parents=True)
    (tmp_path / "eval" / "oracle" / "__init__.py").write_text("from .run import x\n")
    (tmp_path / "eval" / "oracle" / "run.py").write_text("def f():\n    from ..stats import gap\n")
    (tmp_path / "eval" / "stats").mkdir()
    (tmp_path / "eval" / "stats" / "gap.py").write_text("from ..oracle import Grid\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    graph = eval_import_graph(tmp_path)
    assert graph == {
        "eval/oracle/__init__.py": {"eval/oracle/run.py"},
        "eval/oracle/run.py": {"eval/stats/gap.py"},
        "eval/stats/gap.py": {"eval/oracle/__init__.py"},
    }
    assert find_cycle(graph) == ["eval/oracle/__init__.py", "eval/oracle/run.py", "eval/stats/gap.py",
                                 "eval/oracle/__init__.py"]  # fmt: skip


def test_eval_files_import_each_other_without_a_cycle():
    cycle = find_cycle(eval_import_graph())
    assert not cycle, "eval/ import cycle: " + " -> ".join(cycle)


def test_eval_subpackages_import_one_way():
    units: dict[str, set[str]] = {}
    for path, targets in eval_import_graph().items():
        units.setdefault(_unit_of(path), set()).update(_unit_of(t) for t in targets)
    units = {unit: targets - {unit} for unit, targets in units.items()}
    cycle = find_cycle(units)
    assert not cycle, "eval/ subpackages import each other in a circle: " + " -> ".join(cycle)


def test_eval_never_imports_the_command_line():
    for path, names in imported_modules("eval").items():
        upward = {n for n in names if n.split(".")[:2] == ["impedance_gym", "cli"]}
        assert not upward, f"{path} imports {sorted(upward)}: the command line calls eval, not the reverse"


def private_imports(folder: str) -> list[tuple[str, str, str]]:
    """(file, module, name) of every ``from module import _name`` under ``folder``, relative imports resolved."""
    out = []
    for path in sorted((ROOT / folder).rglob("*.py")) if folder else sorted(ROOT.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                package = _package_of(path, ROOT)
                module = ".".join([*package[: len(package) - node.level + 1], *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    out.append((str(path.relative_to(ROOT)), module, alias.name))
    return out


@pytest.mark.parametrize("folder", ["", *PACKAGE_FOLDERS])
def test_no_private_name_is_imported_from_another_package(folder):
    for path, module, name in private_imports(folder):
        own = ".".join(_package_of(ROOT / path, ROOT))
        is_package = (ROOT.joinpath(*module.split(".")[1:]) / "__init__.py").is_file()
        home = module if is_package else module.rpartition(".")[0]  # the package the name is defined in
        assert home == own, f"{path} imports the private {module}.{name} from another package"
