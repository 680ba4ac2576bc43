"""What a user installs: the package list, the shipped artifacts and the wheel in a clean venv.

The repository root is the package ``impedance_gym`` (pyproject.toml's ``package-dir``), so the source tree
is ``Path(impedance_gym.__file__).parent``. The editable install of ``make venv`` finds every module of the
tree whether or not the wheel would ship it; the slow test here installs the wheel instead.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import pytest

import impedance_gym
from impedance_gym.train.config import (
    ALGOS,
    env_ids,
    read_hyperparams_file,
    recorded_hyperparams_file,
    resolve_config,
    resolve_hyperparams_file,
)

ROOT = Path(impedance_gym.__file__).resolve().parent
NOT_SHIPPED = {"tests", "docs", "build", "runs", "__pycache__"}
"""Top-level folders of the tree that are not part of the package (and hidden folders, and *.egg-info)."""

ABSOLUTE_PATH = re.compile(r"(?<![\w.~:/-])/(?:[\w.-]+/)+[\w.-]+")
"""In text: a POSIX absolute path of at least two parts (``/work/main/x``); not ``N/m``, ``../x``, ``https://x/y``."""
MACHINE_PATH = re.compile(rb"/(?:work|home|root|tmp|usr|opt|mnt|srv|var|Users)/[\w.-]+")
"""In binary data (pickles, tensors), where any byte may be a slash: a path under a usual root folder."""


def _skipped(name: str, top: bool) -> bool:
    return name.startswith(".") or name.endswith(".egg-info") or name == "__pycache__" or (top and name in NOT_SHIPPED)


def tree_python_files() -> list[Path]:
    """The ``.py`` files of the package's folders (not descending into tests/, docs/, .venv/, .git/, ...)."""
    found = []
    for folder, subfolders, files in os.walk(ROOT):
        subfolders[:] = [name for name in subfolders if not _skipped(name, top=Path(folder) == ROOT)]
        found += [Path(folder) / name for name in files if name.endswith(".py")]
    return sorted(found)


def source_modules() -> list[str]:
    """Dotted names of every module of the source tree (``impedance_gym.envs.door_v0``, ...), sorted."""
    names = []
    for path in tree_python_files():
        if path == ROOT / "setup.py":
            continue
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names.append(".".join(("impedance_gym", *parts)))
    return sorted(names)


def shipped_artifacts() -> list[Path]:
    """The data files the package ships (agents, hyperparameters, assets) and the recorded training curves."""
    files = [
        *(ROOT / "policies" / "pretrained").glob("*/*"),
        *(ROOT / "train" / "hyperparams").glob("*/*.yml"),
        *(ROOT / "envs" / "assets").glob("*.xml"),
        *(ROOT / "docs" / "training").glob("*.json"),
    ]
    return sorted(path for path in files if path.is_file())


def _absolute_paths(path: Path) -> list[str]:
    """The absolute paths in ``path`` (in each member of a zip: SB3's model holds JSON and tensors)."""
    if path.suffix == ".png":
        return []
    if path.suffix == ".zip":
        with zipfile.ZipFile(path) as archive:
            blobs = [archive.read(name) for name in archive.namelist()]
    else:
        blobs = [path.read_bytes()]
    return [hit for blob in blobs for hit in _paths_in(blob)]


def _paths_in(blob: bytes) -> list[str]:
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError:
        return [m.decode("latin-1") for m in MACHINE_PATH.findall(blob)]
    try:
        data = json.loads(text)
    except ValueError:
        return ABSOLUTE_PATH.findall(text)
    # SB3's model "data" is JSON whose ":serialized:" values are base64 pickles ("/" is a base64 digit).
    found, stack = [], [data]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            for key, value in item.items():
                if key == ":serialized:" and isinstance(value, str):
                    found += _paths_in(base64.b64decode(value))
                else:
                    stack.append(value)
        elif isinstance(item, list):
            stack += item
        elif isinstance(item, str):
            found += ABSOLUTE_PATH.findall(item)
    return found


def test_every_folder_of_modules_is_a_package():
    # setup.py ships every folder with an __init__.py; a folder of modules without one (an implicit namespace
    # package) imports from the tree but is left out of the wheel.
    folders = {path.parent for path in tree_python_files()}
    missing = sorted(
        str(folder.relative_to(ROOT))
        for folder in folders | {parent for f in folders for parent in f.parents if ROOT in parent.parents}
        if not (folder / "__init__.py").is_file()
    )
    assert missing == []
    assert not (ROOT / "tests" / "__init__.py").exists() and not (ROOT / "docs" / "__init__.py").exists()


def test_setup_finds_every_subpackage():
    from setuptools import find_packages

    found = {f"impedance_gym.{name}" for name in find_packages(where=str(ROOT), exclude=["tests", "tests.*"])}
    expected = {name for name in source_modules() if (ROOT.joinpath(*name.split(".")[1:]) / "__init__.py").is_file()}
    assert found | {"impedance_gym"} == expected
    assert {"impedance_gym.envs.scenes", "impedance_gym.eval.robustness"} <= found


def test_absolute_path_patterns():
    text = 'hyperparams_file: /work/main/train/x.yml "/home/u/a" K 500 N/m ../x/y https://a.b/c/d train/hyperparams/a'
    assert ABSOLUTE_PATH.findall(text) == ["/work/main/train/x.yml", "/home/u/a"]
    assert MACHINE_PATH.findall(b"\x80\x04/l/\xbd/work/main/train\x00/tmp/x/home") == [b"/work/main", b"/tmp/x"]


def test_no_absolute_path_in_shipped_artifacts():
    artifacts = shipped_artifacts()
    assert len([p for p in artifacts if p.name == "config.yaml"]) == len(list((ROOT / "policies/pretrained").iterdir()))
    assert len(artifacts) > 100
    found = {str(p.relative_to(ROOT)): hits for p in artifacts if (hits := _absolute_paths(p))}
    assert found == {}


def test_recorded_hyperparams_file_is_package_relative():
    config = resolve_config("impedance_gym/Door-v0", "sac")
    assert config.hyperparams_file == recorded_hyperparams_file("impedance_gym/Door-v0", "sac")
    assert config.hyperparams_file == "train/hyperparams/Door-v0/sac.yml"
    resolved = resolve_hyperparams_file(config.hyperparams_file)
    assert resolved == Path(read_hyperparams_file("impedance_gym/Door-v0", "sac")[2])
    assert resolved.is_file()
    # Runs recorded before the change hold an absolute path: it is kept as it is.
    assert resolve_hyperparams_file("/elsewhere/train/hyperparams/Door-v0/sac.yml") == Path(
        "/elsewhere/train/hyperparams/Door-v0/sac.yml"
    )


def test_shipped_records_name_existing_hyperparams():
    recorded = []
    for path in (ROOT / "policies" / "pretrained").glob("*/config.yaml"):
        recorded += re.findall(r"^hyperparams_file: (.+)$", path.read_text(encoding="utf-8"), re.MULTILINE)
    for path in (ROOT / "docs" / "training").glob("*.json"):
        recorded.append(json.loads(path.read_text(encoding="utf-8"))["config"]["hyperparams_file"])
    assert len(recorded) == len(list((ROOT / "policies/pretrained").iterdir())) + 6
    valid = {recorded_hyperparams_file(i, a) for i in env_ids() for a in ALGOS}
    assert set(recorded) <= valid
    assert all(resolve_hyperparams_file(r).is_file() for r in recorded)


def test_readme_lines_at_most_100_characters():
    long = [
        (n, len(line))
        for n, line in enumerate((ROOT / "README.md").read_text("utf-8").splitlines(), 1)
        if len(line) > 100
    ]
    assert long == []


CLEAN_VENV_CHECK = textwrap.dedent(
    """
    import importlib, json, sys
    from pathlib import Path

    modules, prefix = json.loads(sys.argv[1]), Path(sys.prefix).resolve()
    failed = {}
    for name in modules:
        try:
            importlib.import_module(name)
        except Exception as error:  # reported, the test fails on any
            failed[name] = f"{type(error).__name__}: {error}"
    import gymnasium as gym
    import impedance_gym
    import impedance_gym.policies as policies

    outside = sorted(n for n, m in sys.modules.items() if n.split(".")[0] == "impedance_gym"
                     and getattr(m, "__file__", None) and prefix not in Path(m.__file__).resolve().parents)
    made = {}
    for env_id in sorted(i for i in gym.registry if i.startswith("impedance_gym/")):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        obs, reward, *_ = env.step(env.action_space.sample())
        made[env_id] = [list(obs.shape), float(reward)]
        env.close()
    names = policies.pretrained()
    agent = policies.load("unitmass_v1_ppo_variable_kd_seed0_2M")
    env = agent.make_env()
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs)
    env.step(action)
    print(json.dumps({"failed": failed, "outside": outside, "made": made, "agents": len(names),
                      "agent_path": str(agent.path), "package": impedance_gym.__file__}))
    """
)


def _linked_dependencies(target: Path) -> Path:
    """A folder of symbolic links to this venv's installed distributions, without impedance_gym's own
    (its editable finder, .pth and dist-info), so the clean venv gets the dependencies and not the tree."""
    target.mkdir()
    for site in dict.fromkeys((sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"])):
        for entry in Path(site).iterdir():
            if "impedance_gym" in entry.name or (target / entry.name).exists():
                continue
            (target / entry.name).symlink_to(entry)
    return target


@pytest.mark.slow
def test_wheel_installs_and_runs_in_a_clean_venv(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    run = {"capture_output": True, "text": True, "env": env, "cwd": tmp_path, "check": False}
    # A copy of the tree: setuptools builds in build/ beside the sources, and a stale build/lib would ship.
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".*", "build", "runs", "*.egg-info", "__pycache__"))
    wheels = tmp_path / "wheels"
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(source)], timeout=300, **run
    )
    assert built.returncode == 0, built.stderr
    (wheel,) = wheels.glob("impedance_gym-*.whl")

    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
    shipped = {n[: -len(".py")].replace("/", ".").removesuffix(".__init__") for n in names if n.endswith(".py")}
    assert shipped == set(source_modules())
    data = {f"impedance_gym/{p.relative_to(ROOT)}" for p in shipped_artifacts() if "docs" not in p.parts}
    assert data <= names
    assert "impedance_gym/setup.py" not in names
    assert not [n for n in names if n.startswith(("impedance_gym/tests/", "impedance_gym/docs/"))]

    venv = tmp_path / "venv"
    created = subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], timeout=120, **run)
    assert created.returncode == 0, created.stderr
    python = venv / "bin" / "python"
    installed = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", "--no-index", str(wheel)],
        timeout=300,
        **run,
    )
    assert installed.returncode == 0, installed.stderr
    site = Path(
        subprocess.run(
            [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], timeout=60, **run
        ).stdout.strip()
    )
    deps = _linked_dependencies(tmp_path / "deps")
    (site / "zz_impedance_gym_test_deps.pth").write_text(f"import site; site.addsitedir({str(deps)!r})\n")

    checked = subprocess.run([python, "-c", CLEAN_VENV_CHECK, json.dumps(source_modules())], timeout=400, **run)
    assert checked.returncode == 0, checked.stderr[-4000:]
    report = json.loads(checked.stdout.strip().splitlines()[-1])
    assert report["failed"] == {}
    assert report["outside"] == []
    assert Path(report["package"]).resolve().is_relative_to(venv.resolve())
    assert Path(report["agent_path"]).resolve().is_relative_to(venv.resolve())
    assert sorted(report["made"]) == sorted(env_ids())
    assert report["agents"] == len(list((ROOT / "policies" / "pretrained").iterdir()))

    helped = subprocess.run([venv / "bin" / "impedance-gym", "--help"], timeout=120, **run)
    assert helped.returncode == 0, helped.stderr
    assert "usage: impedance-gym" in helped.stdout
    dependencies = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "check"], timeout=120, **run)
    assert dependencies.returncode == 0, dependencies.stdout + dependencies.stderr
