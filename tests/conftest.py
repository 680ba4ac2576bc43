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
