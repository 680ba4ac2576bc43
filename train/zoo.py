"""The shipped hyperparameters in the form rl-zoo3 reads, so ``python -m rl_zoo3.train`` trains the same agents.

rl-zoo3 takes ``--conf-file`` as a YAML path or as a Python module with a
``hyperparams`` dict (env id -> entry). The modules ``zoo_ppo``, ``zoo_sac``
and ``zoo_td3`` of this package are such modules, built from the same
per-env YAMLs ``impedance-gym train`` reads, so nothing is written twice::

    python -m rl_zoo3.train --gym-packages impedance_gym --env impedance_gym/UnitMass-v0 \\
        --algo ppo --conf-file impedance_gym.train.zoo_ppo --env-kwargs gains:"'variable_kd'"
"""

from __future__ import annotations

from typing import Any

from .config import check_algo, env_ids, hyperparams_folder, read_hyperparams_file


def zoo_hyperparams(algo: str) -> dict[str, dict[str, Any]]:
    """``{env id: rl-zoo3 entry}`` for every env with a YAML for ``algo``."""
    algo = check_algo(algo)
    return {
        env_id: read_hyperparams_file(env_id, algo)[0]
        for env_id in env_ids()
        if hyperparams_folder(env_id).joinpath(f"{algo}.yml").is_file()
    }
