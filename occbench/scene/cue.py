"""Where a task's critical cue is: its place at each init state, their spread, their mean.

The cue (the sheet's ``Critical cue: [part <part> of] <instance>``) is read from the
compiled model at each stored init state:

* its position is the mean of its geoms' centres (the part's geoms for a part);
* its yaw is the heading of the instance that holds it (its root body's x axis in the
  table plane), in radians.

The spread over a task's init states is the largest distance between two of the
positions (cm) and the yaw range: the smallest arc that holds every yaw (degrees).

``CueShift`` is what a cue-blind reader sees: the instance holding the cue carried by
one rigid motion (a turn about the vertical and a translation), from where it stood at
the episode's init state to its mean place over the task's init states. Everything a
reader takes from ``MjData`` about that instance's bodies, geoms and sites is moved by
it; nothing else is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from occbench.bddl import Problem
from occbench.scene.errors import CueError
from occbench.scene.index import SceneIndex
from occbench.scene.visibility import resolve_target

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass(frozen=True)
class CuePose:
    """The cue at one instant.

    Attributes:
        position: world position of the cue (mean of its geoms' centres), metres.
        root: world position of the root body of the instance holding it.
        yaw: heading of that instance in the table plane, radians in (-pi, pi].
    """

    position: np.ndarray
    root: np.ndarray
    yaw: float


def cue_owner(problem: Problem) -> str:
    """The instance that holds the task's critical cue."""
    if problem.critical_cue is None:
        raise CueError(
            f"{problem.path or problem.name}: the sheet has no 'Critical cue: <instance>' line"
        )
    return problem.critical_cue.instance


def yaw_of(rot: np.ndarray) -> float:
    """The heading of a rotation matrix's x axis in the table plane."""
    rot = np.asarray(rot).reshape(3, 3)
    return math.atan2(rot[1, 0], rot[0, 0])


def pose_of(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    index: SceneIndex,
    name: str,
    part: str | None = None,
) -> CuePose:
    """The pose of an object of interest in ``data`` (kinematics already computed).

    ``name`` is an instance (with an optional ``part``) or a site key, which stands for
    the body holding the site (a drawer for ``wooden_cabinet_1_bottom_region``).
    """
    owner = index.instance(index.sites[name].owner if name in index.sites else name)
    geoms = resolve_target(model, index, name, part).geoms
    if len(geoms) == 0:
        raise CueError(f"{name}{'.' + part if part else ''} has no geoms")
    return CuePose(
        data.geom_xpos[geoms].mean(axis=0).copy(),
        data.xpos[owner.root_body].copy(),
        yaw_of(data.xmat[owner.root_body]),
    )


def pose_now(
    model: mujoco.MjModel, data: mujoco.MjData, index: SceneIndex, problem: Problem
) -> CuePose:
    """The critical cue's pose in ``data`` as it stands (kinematics already computed)."""
    cue_owner(problem)
    cue = problem.critical_cue
    assert cue is not None
    return pose_of(model, data, index, cue.instance, cue.part)


def poses_at(
    model: mujoco.MjModel,
    index: SceneIndex,
    states: np.ndarray,
    name: str,
    part: str | None = None,
) -> list[CuePose]:
    """An object's pose at each flattened state (``mjSTATE_INTEGRATION``)."""
    data = mujoco.MjData(model)
    out = []
    for state in np.atleast_2d(states):
        mujoco.mj_setState(model, data, np.asarray(state, dtype=np.float64), STATE_SPEC)
        mujoco.mj_kinematics(model, data)
        out.append(pose_of(model, data, index, name, part))
    return out


def cue_poses(
    model: mujoco.MjModel, index: SceneIndex, problem: Problem, states: np.ndarray
) -> list[CuePose]:
    """The critical cue's pose at each flattened init state."""
    cue_owner(problem)
    cue = problem.critical_cue
    assert cue is not None
    return poses_at(model, index, states, cue.instance, cue.part)


def yaw_range(yaws: Sequence[float]) -> float:
    """The smallest arc (radians) that holds every angle of ``yaws``."""
    a = np.sort(np.mod(np.asarray(yaws, dtype=float), 2 * math.pi))
    if len(a) < 2:
        return 0.0
    gaps = np.diff(np.append(a, a[0] + 2 * math.pi))
    return float(2 * math.pi - gaps.max())


@dataclass(frozen=True)
class Spread:
    """How far a cue's place moves over a task's init states."""

    cm: float
    """The largest distance between two of its positions, in centimetres."""
    deg: float
    """Its yaw range, in degrees."""
    states: int
    """How many init states it was measured over."""


def spread(poses: Sequence[CuePose]) -> Spread:
    """The largest distance between two positions (cm) and the yaw range (degrees)."""
    if not poses:
        raise CueError("no init states to measure the cue's spread over")
    p = np.stack([q.position for q in poses])
    dist = np.sqrt(((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)).max()
    return Spread(
        round(float(dist) * 100, 2),
        round(math.degrees(yaw_range([q.yaw for q in poses])), 2),
        len(poses),
    )


def mean_pose(poses: Sequence[CuePose]) -> CuePose:
    """The mean of the poses: mean positions and the circular mean of the yaws."""
    if not poses:
        raise CueError("no init states to average the cue's pose over")
    yaws = np.array([q.yaw for q in poses])
    return CuePose(
        np.mean([q.position for q in poses], axis=0),
        np.mean([q.root for q in poses], axis=0),
        math.atan2(np.sin(yaws).mean(), np.cos(yaws).mean()),
    )


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class CueShift:
    """A copy of the live simulation in which the cue's instance stands at its mean place.

    ``refresh()`` copies the live ``MjData`` into ``data`` and moves the instance's bodies,
    geoms and sites there by the rigid motion taking ``start`` (the instance's pose at the
    episode's init state) to ``target`` (its mean pose): a reader of ``data`` sees the
    cue where it stands on average, and moving as it moves.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        live: mujoco.MjData,
        index: SceneIndex,
        problem: Problem,
        start: CuePose,
        target: CuePose,
    ) -> None:
        self.model, self.live = model, live
        self.data = mujoco.MjData(model)
        owner = index.instance(cue_owner(problem))
        self.bodies = np.asarray(owner.bodies, dtype=int)
        self.geoms = np.flatnonzero(np.isin(model.geom_bodyid, self.bodies))
        self.sites = np.flatnonzero(np.isin(model.site_bodyid, self.bodies))
        self.turn = _rot_z(target.yaw - start.yaw)
        self.pivot, self.to = start.root.copy(), target.root.copy()
        self.quat = np.empty(4)
        mujoco.mju_mat2Quat(self.quat, self.turn.reshape(-1))
        self.refresh()

    def move(self, points: np.ndarray) -> np.ndarray:
        """World points carried by the shift."""
        return (points - self.pivot) @ self.turn.T + self.to

    def refresh(self) -> None:
        """Copy the live state and move the cue's instance to its mean place."""
        d = self.data
        mujoco.mj_copyData(d, self.model, self.live)
        b, g, s, r = self.bodies, self.geoms, self.sites, self.turn
        d.xpos[b] = self.move(d.xpos[b])
        d.xipos[b] = self.move(d.xipos[b])
        d.xmat[b] = (r @ d.xmat[b].reshape(-1, 3, 3)).reshape(-1, 9)
        d.ximat[b] = (r @ d.ximat[b].reshape(-1, 3, 3)).reshape(-1, 9)
        for i in b:
            q = np.empty(4)
            mujoco.mju_mulQuat(q, self.quat, d.xquat[i])
            d.xquat[i] = q
        d.geom_xpos[g] = self.move(d.geom_xpos[g])
        d.geom_xmat[g] = (r @ d.geom_xmat[g].reshape(-1, 3, 3)).reshape(-1, 9)
        d.site_xpos[s] = self.move(d.site_xpos[s])
        d.site_xmat[s] = (r @ d.site_xmat[s].reshape(-1, 3, 3)).reshape(-1, 9)
