"""Shipping sbx agents (issue 24): an exported sbx agent's model.zip is plain arrays and JSON
(policies.sbx_artifact), so it loads through ``policies.load`` from another folder, another working directory
and another copy of the source tree, and predicts exactly what the trained agent predicts."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

import impedance_gym
import impedance_gym.policies as policies
from impedance_gym.control.exceptions import ImpedanceGymError
from impedance_gym.policies.sbx_artifact import FORMAT, FORMAT_VERSION, InvalidAgentFileError, read_spec

UNIT_MASS_V1 = "impedance_gym/UnitMass-v1"
SPEC = {"format": FORMAT, "version": FORMAT_VERSION, "algo": "sbx_sac", "policy_kwargs": {}}

_LOAD_ELSEWHERE = """
import json, sys
import numpy as np
import impedance_gym
from impedance_gym import policies
agent = policies.load(sys.argv[1])
obs = np.load(sys.argv[2])
np.save(sys.argv[3], agent.predict(obs, deterministic=True)[0])
print(json.dumps({"package": impedance_gym.__file__, "model": type(agent.model).__module__}))
"""


def _agent_folder(tmp_path: Path, model_bytes: bytes, algo: str = "sbx_sac") -> Path:
    """A folder shaped like an exported agent (config.yaml, model.zip) with the given model file."""
    folder = tmp_path / "agent"
    folder.mkdir(parents=True)
    config = {"env_id": UNIT_MASS_V1, "algo": algo, "gains": "fixed", "seed": 0, "env_kwargs": {},
              "hyperparams": {}}  # fmt: skip
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    (folder / "model.zip").write_bytes(model_bytes)
    return folder


def _zip(members: dict[str, bytes]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buffer.getvalue()


@pytest.mark.parametrize(
    ("model_bytes", "message"),
    [
        (b"not a zip at all", r"is not a zip file \(corrupt or truncated\)"),
        (_zip({"policy.json": b"{}"})[:40], r"is not a zip file"),  # truncated
        (_zip({"data": b"{}", "pytorch_variables.pth": b""}), r"holds no policy.json: not a shipped sbx policy"),
        (_zip({"policy.json": b"{not json"}), r"policy.json is not JSON"),
        (_zip({"policy.json": json.dumps({**SPEC, "format": "someone.else"}).encode()}), r"format is 'someone.else'"),
        (_zip({"policy.json": json.dumps({**SPEC, "version": 99}).encode()}), r"format version 99; this reader knows"),
        (_zip({"policy.json": json.dumps({**SPEC, "algo": "sbx_crossq"}).encode()}),
         r"holds a 'sbx_crossq' policy, but the agent's config says 'sbx_sac'"),
    ],
)  # fmt: skip
def test_a_corrupt_or_foreign_sbx_model_file_is_a_typed_error(tmp_path, model_bytes, message) -> None:
    folder = _agent_folder(tmp_path, model_bytes)
    with pytest.raises(InvalidAgentFileError, match=message) as error:
        policies.load(folder)
    assert isinstance(error.value, ValueError) and isinstance(error.value, ImpedanceGymError)
    assert policies.InvalidAgentFileError is InvalidAgentFileError


def test_read_spec_reads_the_format_and_version(tmp_path) -> None:
    path = tmp_path / "model.zip"
    path.write_bytes(_zip({"policy.json": json.dumps(SPEC).encode()}))
    assert read_spec(path) == SPEC


def _source_copy(dest: Path) -> Path:
    """A copy of the package's source (no shipped agents, caches or runs) at ``dest/impedance_gym``."""
    root = Path(impedance_gym.__file__).parent
    ignore = shutil.ignore_patterns("__pycache__", "pretrained", "runs", ".git", "*.zip", "*.pkl", "*.png", "*.mp4")
    shutil.copytree(root, dest / "impedance_gym", ignore=ignore)
    return dest


@pytest.mark.slow  # a short sbx training (compiles sbx's update, ~20 CPU-s) and a second interpreter importing JAX
def test_an_exported_sbx_agent_loads_elsewhere_and_predicts_exactly_as_trained(tmp_path) -> None:
    from impedance_gym.train.config import resolve_config
    from impedance_gym.train.export import export_run
    from impedance_gym.train.run import train

    run = {"eval_freq": 0, "checkpoint_freq": 0, "demo_episodes": 2}
    config = resolve_config(UNIT_MASS_V1, "sbx_sac", gains="variable_kd", steps=256, seed=5, run=run)
    result = train(config, tmp_path / "run", verbose=0)
    trained = policies.load(result.out, snapshot="final")  # SB3's zip of the run, in this venv
    dest = export_run(result.out, "sbx-test", dest_root=tmp_path / "exported", snapshot="final")
    assert (dest / "model.zip").stat().st_size < 200_000
    # plain data only: JSON and .npy members, none naming a path of this machine
    forbidden = {os.fsencode(p) for p in (sys.prefix, Path(impedance_gym.__file__).parent, tmp_path, Path.home())}
    with zipfile.ZipFile(dest / "model.zip") as archive:
        for name in archive.namelist():
            assert name.endswith((".json", ".npy")), name
            data = archive.read(name)
            assert not any(path in data for path in forbidden), name
            if name.endswith(".npy"):
                np.load(io.BytesIO(data), allow_pickle=False)
    assert not any(path in (dest / "vecnormalize.pkl").read_bytes() for path in forbidden)
    # the agent loaded in this process acts as the trained one, bit for bit
    env = trained.make_env()
    env.observation_space.seed(0)
    observations = np.stack([env.observation_space.sample() for _ in range(64)]).astype(np.float32)
    observations[:8] = [env.reset(seed=s)[0] for s in range(8)]
    env.close()
    expected = trained.predict(observations, deterministic=True)[0]
    assert np.abs(expected).max() > 1e-3  # a non-trivial policy to compare
    shipped = policies.load(dest)
    np.testing.assert_array_equal(shipped.predict(observations, deterministic=True)[0], expected)
    assert shipped.config.algo == "sbx_sac" and type(shipped.model) is type(trained.model)
    # ... and so does it in another interpreter, another working directory, a copy of the source tree
    moved = tmp_path / "elsewhere" / "agent"
    shutil.copytree(dest, moved)
    source = _source_copy(tmp_path / "other_source")
    np.save(tmp_path / "obs.npy", observations)
    workdir = tmp_path / "cwd"
    workdir.mkdir()
    environ = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    done = subprocess.run(
        [sys.executable, "-c", _LOAD_ELSEWHERE, str(moved), str(tmp_path / "obs.npy"), str(tmp_path / "act.npy")],
        cwd=workdir, env={**environ, "PYTHONPATH": str(source)}, capture_output=True, text=True, timeout=300,
        check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert Path(report["package"]).is_relative_to(source) and report["model"].startswith("sbx.")
    np.testing.assert_array_equal(np.load(tmp_path / "act.npy"), expected)
    # a file whose arrays do not fit the networks its policy_kwargs build is refused, naming the member
    with zipfile.ZipFile(dest / "model.zip") as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    kernel = next(name for name in members if name.startswith("actor/params/") and name.endswith("kernel.npy"))
    buffer = io.BytesIO()
    np.save(buffer, np.zeros((3, 3), np.float32))
    broken = _agent_folder(tmp_path / "broken", _zip({**members, kernel: buffer.getvalue()}))
    (broken / "config.yaml").write_text((dest / "config.yaml").read_text())
    with pytest.raises(InvalidAgentFileError, match=r"is float32\[3, 3\], the network's float32"):
        policies.load(broken)
    missing = _agent_folder(tmp_path / "missing", _zip({k: v for k, v in members.items() if k != kernel}))
    (missing / "config.yaml").write_text((dest / "config.yaml").read_text())
    with pytest.raises(InvalidAgentFileError, match=r"are not the networks'"):
        policies.load(missing)
