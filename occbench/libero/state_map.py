"""LIBERO's flattened states mapped into occbench's model by joint name, not by position.

A LIBERO init state is ``sim.get_state().flatten()`` of LIBERO's own model:
``[time, qpos (nq), qvel (nv)]``, with the joints in the order LIBERO's
``BDDLBaseDomain._load_model`` adds them to robosuite's ``ManipulationTask``:

1. the robot's arm joints (``robot0_joint1`` .. ``7``), then its gripper's
   (``gripper0_right_finger_joint1``, ``2``; robosuite 1.4 named them
   ``gripper0_finger_joint1``, ``2``);
2. every ``:objects`` instance, then every ``:fixtures`` instance (less the arena's
   own table or floor, which has no joint), each with its joints in the order of its
   XML (the free joint ``<instance>_joint0`` first, when it has one). LIBERO's BDDL
   reader keys instances by category in a dict, so instances come grouped by
   category, categories in the order they are first declared.

This module rebuilds that order from occbench's compiled model (its joint names and
types) and the task's Problem, checks it against the file's state size, and
writes each LIBERO state into occbench's flattened layout (``mjSTATE_INTEGRATION``,
as ``OccEnv.get_state``/``set_state`` use), leaving every other field at the base
state's value.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from occbench.bddl import Problem
from occbench.libero.errors import StateMapError

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
"""occbench's flattened state (the same spec as occbench.env)."""
ROBOT_PREFIXES = ("robot0_", "gripper0_")
"""Joints of the robot (arm first, gripper second), ahead of every instance's."""
RENAMED = {
    "gripper0_finger_joint1": "gripper0_right_finger_joint1",
    "gripper0_finger_joint2": "gripper0_right_finger_joint2",
}
"""LIBERO's robosuite-1.4 joint names that robosuite 1.5 renamed."""
_QPOS = {0: 7, 1: 4, 2: 1, 3: 1}  # mjtJoint: free, ball, slide, hinge
_QVEL = {0: 6, 1: 3, 2: 1, 3: 1}


def occbench_joint_name(libero_name: str) -> str:
    """occbench's (robosuite 1.5's) name of a joint of LIBERO's model."""
    return RENAMED.get(libero_name, libero_name)


def instance_order(problem: Problem) -> list[str]:
    """Instances in the order LIBERO adds them: objects, then fixtures, by category groups."""
    order: list[str] = []
    for decls in (
        [d for d in problem.declarations if not d.fixture],
        [d for d in problem.declarations if d.fixture],
    ):
        categories = list(dict.fromkeys(d.category for d in decls))
        order += [d.name for c in categories for d in decls if d.category == c]
    return order


def owner(joint: str, instances: Sequence[str]) -> str | None:
    """The instance a joint belongs to (the longest ``<instance>_`` prefix), or None."""
    best = None
    for name in instances:
        if joint.startswith(name + "_") and (best is None or len(name) > len(best)):
            best = name
    return best


def libero_joint_order(problem: Problem, joints: Sequence[str]) -> tuple[list[str], list[str]]:
    """``joints`` (occbench's names, in its model's order) sorted into LIBERO's order.

    Returns (LIBERO's order, the joints LIBERO's model does not have). Within the
    robot and within each instance the model's own order is kept: both models compile
    the same XML for it.
    """
    instances = instance_order(problem)
    robot: dict[str, list[str]] = {p: [] for p in ROBOT_PREFIXES}
    by_instance: dict[str, list[str]] = {name: [] for name in instances}
    extra: list[str] = []
    for joint in joints:
        prefix = next((p for p in ROBOT_PREFIXES if joint.startswith(p)), None)
        if prefix is not None:
            robot[prefix].append(joint)
            continue
        inst = owner(joint, instances)
        (by_instance[inst] if inst is not None else extra).append(joint)
    ordered = [j for p in ROBOT_PREFIXES for j in robot[p]]
    ordered += [j for name in instances for j in by_instance[name]]
    return ordered, extra


@dataclass(frozen=True)
class StateMap:
    """Where each LIBERO state entry goes in occbench's flattened state.

    Attributes:
        joints: occbench joint names in LIBERO's order.
        unmapped: occbench joints LIBERO's states say nothing about (kept at the base).
        source_size: LIBERO's flattened state size (1 + nq + nv).
        target_size: occbench's flattened state size.
    """

    joints: tuple[str, ...]
    unmapped: tuple[str, ...]
    source_size: int
    target_size: int
    _src: np.ndarray
    _dst: np.ndarray

    @classmethod
    def build(cls, problem: Problem, model: mujoco.MjModel) -> StateMap:
        """The map for ``problem``'s LIBERO states into ``model`` (occbench's compiled model)."""
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
        ordered, extra = libero_joint_order(problem, names)
        jid = {n: j for j, n in enumerate(names)}
        types = [int(model.jnt_type[jid[n]]) for n in ordered]
        nq = sum(_QPOS[t] for t in types)
        nv = sum(_QVEL[t] for t in types)
        # occbench's layout: time, then qpos, then qvel (mjSTATE_INTEGRATION's first fields)
        src, dst = [0], [0]
        sq, sv = 1, 1 + nq
        for name, t in zip(ordered, types, strict=True):
            j = jid[name]
            dq, dv = 1 + int(model.jnt_qposadr[j]), 1 + model.nq + int(model.jnt_dofadr[j])
            src += range(sq, sq + _QPOS[t])
            dst += range(dq, dq + _QPOS[t])
            src += range(sv, sv + _QVEL[t])
            dst += range(dv, dv + _QVEL[t])
            sq, sv = sq + _QPOS[t], sv + _QVEL[t]
        return cls(
            joints=tuple(ordered),
            unmapped=tuple(extra),
            source_size=1 + nq + nv,
            target_size=int(mujoco.mj_stateSize(model, STATE_SPEC)),
            _src=np.asarray(src, dtype=np.intp),
            _dst=np.asarray(dst, dtype=np.intp),
        )

    def qpos_layout(self, model: mujoco.MjModel) -> list[tuple[str, int, int]]:
        """(joint, LIBERO qpos address, LIBERO dof address) in LIBERO's order."""
        out, q, v = [], 0, 0
        for name in self.joints:
            t = int(model.jnt_type[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)])
            out.append((name, q, v))
            q, v = q + _QPOS[t], v + _QVEL[t]
        return out

    def apply(
        self, states: np.ndarray, base: np.ndarray, origin: str = "init states"
    ) -> np.ndarray:
        """LIBERO's (n, source_size) states as occbench's (n, target_size), over ``base``."""
        states = np.asarray(states, dtype=np.float64)
        base = np.asarray(base, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != self.source_size:
            raise StateMapError(
                f"{origin}: states of shape {states.shape}, but LIBERO's model of this task "
                f"has flattened states of size {self.source_size} (1 + nq + nv over "
                f"{len(self.joints)} joints): the task file and the init file disagree"
            )
        if base.shape != (self.target_size,):
            raise StateMapError(f"base state has shape {base.shape}, not ({self.target_size},)")
        out = np.repeat(base[None], len(states), axis=0)
        out[:, self._dst] = states[:, self._src]
        return out


def default_state(model: mujoco.MjModel) -> np.ndarray:
    """The model's flattened state at its defaults (qpos0, zero velocities and controls)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    out = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, out, STATE_SPEC)
    return out
