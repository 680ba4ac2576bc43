"""Settings of the whole test session (each xdist worker runs these hooks in its own process)."""

from __future__ import annotations

import gc

import pytest


def pytest_collection_finish(session: pytest.Session) -> None:
    """Freeze the objects that exist once every test module is imported (modules, functions, the collected
    items: about 0.4 M objects with torch, SB3 and robosuite loaded), so the garbage collector stops scanning
    them. robosuite calls ``gc.collect()`` each time an env closes; over that heap one call took 0.18 s here,
    and 60 env tests spent 47 s of 122 s in the collector (5 s once frozen). Frozen objects are never freed,
    which costs nothing for objects that live as long as the session anyway."""
    gc.freeze()


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config: pytest.Config, log: object) -> object | None:
    """With ``-n`` and no ``--dist`` given, send whole modules to a worker (xdist's ``loadscope``) instead of single
    tests (``load``): the module-scoped fixtures (env builds, scripted rollouts, tiny training runs) are then built
    once, not once per worker. On five env-heavy modules: 63.2 -> 58.1 CPU-s (-n 2, load 5 on 2 cores)."""
    if config.getvalue("dist") != "load" or any(arg.startswith("--dist") for arg in config.invocation_params.args):
        return None
    from xdist.scheduler import LoadScopeScheduling

    return LoadScopeScheduling(config, log)
