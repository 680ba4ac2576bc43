"""Compiled copies of the two per-step calls of robosuite's ``Wipe.reward`` that cost most (robosuite 1.5.2).

``Wipe.reward`` runs once per policy step inside robosuite's ``_post_action``; its bookkeeping (which markers
the tool wiped) is what ``WipeEnv`` reads. Two of its calls loop in Python:

* ``Wipe._get_active_markers``: for each of the 100 markers, a dozen 3-vector numpy calls (about 1.75 ms of a
  contact step on the issue-25 machine; it runs whenever the arm is neither colliding nor at a joint limit);
* ``check_contact(robot_model)``: a ``geom_id2name`` and a list search per contact (every step).

:func:`install` replaces both on one robosuite ``Wipe`` instance with compiled equivalents that take the same
decisions from the same floating-point operations (the dot products through numpy's own ``cblas_ddot``, the
function ``np.dot`` calls), so the same markers are wiped in the same order. Everything else in ``reward`` is
robosuite's own.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numba
import numpy as np

from ..law_kernel import DDOT, ccall_double, native_functions


@numba.njit(cache=True, inline="always")
def _dot(ddot, a, b) -> float:
    return ccall_double(ddot, (np.int64(a.shape[0]), a.ctypes.data, np.int64(1), b.ctypes.data, np.int64(1)))


@numba.njit(cache=True, inline="always")
def _is_left(p0, p1, p2) -> float:
    return (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p2[0] - p0[0]) * (p1[1] - p0[1])


@numba.njit(cache=True)
def active_markers(ddot, corners, markers, out) -> int:
    """robosuite's ``Wipe._get_active_markers`` arithmetic: marks ``out[i] = 1`` for each marker inside the tool's
    footprint and less than 2 cm above its plane (markers (m, 3), world; the tool's corner geoms ``corners``
    (4, 3)), in marker order. Returns how many are marked (``out`` is written in full)."""
    c1, c2, c3, c4 = corners[0].copy(), corners[1].copy(), corners[2].copy(), corners[3].copy()
    v1 = c1 - c2
    v1 /= math.sqrt(_dot(ddot, v1, v1))
    v2 = c4 - c2
    v2 /= math.sqrt(_dot(ddot, v2, v2))
    d1, d2, d3, d4 = c1 - c2, c2 - c2, c3 - c2, c4 - c2
    t1 = np.array([_dot(ddot, d1, v1), _dot(ddot, d1, v2)])
    t2 = np.array([_dot(ddot, d2, v1), _dot(ddot, d2, v2)])
    t3 = np.array([_dot(ddot, d3, v1), _dot(ddot, d3, v2)])
    t4 = np.array([_dot(ddot, d4, v1), _dot(ddot, d4, v2)])
    normal = np.empty(3)  # np.cross(v1, v2): a1 b2 - a2 b1, ...
    normal[0] = v1[1] * v2[2] - v1[2] * v2[1]
    normal[1] = v1[2] * v2[0] - v1[0] * v2[2]
    normal[2] = v1[0] * v2[1] - v1[1] * v2[0]
    normal /= math.sqrt(_dot(ddot, normal, normal))
    count = 0
    for i in range(markers.shape[0]):
        out[i] = 0
        position = markers[i].copy()
        v = position - c2
        dist = _dot(ddot, v, normal)
        if dist > 0.0 and dist < 0.02:
            projected = position - dist * normal
            offset = projected - c2
            p = np.array([_dot(ddot, offset, v1), _dot(ddot, offset, v2)])
            # PointInRectangle(t1, t2, t4, t3, p)
            if (
                _is_left(t1, t2, p) < 0
                and _is_left(t2, t4, p) < 0
                and _is_left(t4, t3, p) < 0
                and _is_left(t3, t1, p) < 0
            ):
                out[i] = 1
                count += 1
    return count


def install(env: Any) -> bool:
    """Replace ``env._get_active_markers`` and ``env.check_contact`` (a robosuite ``Wipe``) with the compiled
    equivalents; returns False (and changes nothing) where numpy's ``cblas_ddot`` is not found."""
    functions = native_functions()
    if functions is None:
        return False
    ddot = int(functions[DDOT])
    model, data = env.sim.model._model, env.sim.data._data
    markers = list(env.model.mujoco_arena.markers)
    marker_bodies = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, m.root_body) for m in markers])
    flags = np.zeros(len(markers), dtype=np.int64)
    geom_ids: dict[tuple[str, ...], np.ndarray] = {}
    stock_check_contact = env.check_contact
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)]
    masks: dict[int, np.ndarray] = {}

    def get_active_markers(c_geoms) -> list:
        key = tuple(c_geoms)
        ids = geom_ids.get(key)
        if ids is None:
            ids = geom_ids[key] = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in key])
        if data.ncon == 0:  # robosuite's own shortcut
            return []
        if active_markers(ddot, data.geom_xpos[ids], data.xpos[marker_bodies], flags) == 0:
            return []
        return [markers[i] for i in np.flatnonzero(flags)]

    def check_contact(geoms_1, geoms_2=None) -> bool:
        contact_geoms = getattr(geoms_1, "contact_geoms", None)
        if geoms_2 is not None or contact_geoms is None:
            return stock_check_contact(geoms_1, geoms_2)
        mask = masks.get(id(geoms_1))
        if mask is None:  # the geoms whose name robosuite's check_contact would find in the model's contact_geoms
            wanted = set(contact_geoms)
            mask = masks[id(geoms_1)] = np.array([name in wanted for name in names])
        ncon = data.ncon
        if ncon == 0:
            return False
        contact = data.contact  # geom1 and geom2, the fields robosuite reads
        return bool(mask[contact.geom1[:ncon]].any() or mask[contact.geom2[:ncon]].any())

    env._get_active_markers = get_active_markers
    env.check_contact = check_contact
    return True
