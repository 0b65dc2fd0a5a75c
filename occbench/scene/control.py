"""robosuite's control substeps without their per-call lookups (same numbers, less Python).

robosuite runs the robot's controller at every physics substep (25 per 20 Hz step).
Between two policy steps a substep only re-reads the state, runs the arm's OSC and the
gripper's controller and writes ``ctrl``; robosuite does that through about 60 Python
calls that look the same things up again each time: the action size three times (each
concatenating the action limits), the controller's base pose twice, site ids by name,
one MuJoCo Jacobian per row block (four ``mj_jacSite`` for the reference site), and the
actuator index lists and control ranges.

:class:`LeanControl` does those substeps with the lookups made once per model: the same
MuJoCo calls on the same inputs, the same numpy operations in the same order, so the
torques, and every qpos after, are bit for bit robosuite's (tests/scene/
test_scene_control.py drives both paths with the same actions and compares them). The
policy step itself (new goal, interpolators, proprioception buffers) still runs through
robosuite's own ``robot.control``. Robots it was not written for (not a fixed-base robot
with a ``BASIC`` composite controller, an ``OSC_POSE``/``OSC_POSITION`` arm on one
reference site and a gripper controller, lite physics) are left to robosuite.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

LEAN_ARMS = ("OperationalSpaceController",)


class LeanControl:
    """One robot's between-policy-step control substep, its lookups made once.

    Args:
        robot: a robosuite robot already set up on ``sim`` (``setup_references`` done).
        sim: robosuite's ``MjSim`` of the env.
    """

    def __init__(self, robot: Any, sim: Any) -> None:
        self.robot, self.sim = robot, sim
        self.composite = robot.composite_controller
        m = sim.model._model
        self._m, self._d = m, sim.data._data
        self._arms = []
        for arm in self.composite.arms:
            ctrl = self.composite.part_controllers[arm]
            base = m.site(f"{ctrl.naming_prefix}{ctrl.part_name}_center").id
            ref = m.site(ctrl.ref_name).id
            qvel = np.asarray(ctrl.qvel_index)
            self._arms.append((ctrl, base, ref, np.asarray(ctrl.qpos_index), qvel))
        self._parts = []
        for name, ctrl in self.composite.part_controllers.items():
            if not robot._enabled_parts.get(name, False):
                continue
            idx = np.asarray(robot._ref_actuators_indexes_dict[name])
            low = m.actuator_ctrlrange[idx, 0].copy()
            high = m.actuator_ctrlrange[idx, 1].copy()
            self._parts.append((ctrl, idx, low, high))
        self._nv = m.nv

    @staticmethod
    def fits(robot: Any, sim: Any) -> bool:
        """True for the robots this fast path was written and tested for."""
        from robosuite.controllers.composite.composite_controller import CompositeController
        from robosuite.controllers.parts.gripper.gripper_controller import GripperController
        from robosuite.robots.fixed_base_robot import FixedBaseRobot

        composite = getattr(robot, "composite_controller", None)
        if type(composite) is not CompositeController or not isinstance(
            robot, FixedBaseRobot
        ):
            return False
        for name, ctrl in composite.part_controllers.items():
            if name in composite.arms:
                if type(ctrl).__name__ not in LEAN_ARMS or not ctrl.lite_physics:
                    return False
                if ctrl.num_ref_sites != 1 or not isinstance(ctrl.ref_name, str):
                    return False
            elif not isinstance(ctrl, GripperController):
                return False
        return all(robot._enabled_parts.get(n, False) for n in composite.part_controllers)

    def current(self) -> bool:
        """True while this cache still describes the robot's controllers and model."""
        return (
            self.robot.composite_controller is self.composite
            and self.sim.model._model is self._m
            and self.sim.data._data is self._d
            and all(
                self.composite.part_controllers.get(c.part_name) is c for c, *_ in self._parts
            )
        )

    def substep(self) -> None:
        """One control substep that is not a policy step: state in, ``ctrl`` out."""
        d = self._d
        for ctrl, base, ref, qpos_index, qvel_index in self._arms:
            # the controller's frame (robosuite: update_state, called twice per substep)
            ctrl.update_origin(
                np.array(d.site_xpos[base]), np.array(d.site_xmat[base].reshape(3, 3))
            )
            if ctrl.new_update:  # then the controller's own update() has nothing left to do
                self._update_arm(ctrl, ref, qpos_index, qvel_index)
        for ctrl, idx, low, high in self._parts:
            d.ctrl[idx] = np.clip(ctrl.run_controller(), low, high)

    def _update_arm(
        self, ctrl: Any, ref: int, qpos_index: np.ndarray, qvel_index: np.ndarray
    ) -> None:
        """robosuite's ``Controller.update`` under lite physics, one ``mj_jacSite`` for both."""
        m, d = self._m, self._d
        ctrl.ref_pos[:] = d.site_xpos[ref]
        ctrl.ref_ori_mat[:, :] = d.site_xmat[ref].reshape(3, 3)
        jacp = np.zeros((3, self._nv))
        jacr = np.zeros((3, self._nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, ref)
        ctrl.ref_pos_vel[:] = np.dot(jacp, d.qvel)
        ctrl.ref_ori_vel[:] = np.dot(jacr, d.qvel)
        ctrl.J_pos[:, :] = jacp[:, qvel_index]
        ctrl.J_ori[:, :] = jacr[:, qvel_index]
        ctrl.J_full[:, :] = np.vstack([ctrl.J_pos, ctrl.J_ori])
        ctrl.joint_pos = d.qpos[qpos_index]
        ctrl.joint_vel = d.qvel[qvel_index]
        mass = np.ndarray(shape=(self._nv, self._nv), dtype=np.float64, order="C")
        mujoco.mj_fullM(m, mass, d.qM)
        ctrl.mass_matrix = mass[qvel_index, :][:, qvel_index]
        ctrl.new_update = False
