"""Grasp geometry shared by several plans."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from occbench.policies.scripted.motion import (
    CLOSE,
    MAX_DROT,
    OPEN,
    Actions,
    Motion,
    axis_angle,
    closing_yaw,
)
from occbench.policies.scripted.parts import Drawer, Handle, drawer, instance_box, region_half
from occbench.scene.index import TABLE_TOP_Z
from occbench.scene.view import SceneView

BOWL_RIM = 0.058  # metres from the bowl's axis to the middle of its wall
BOWL_GRIP_Z = 0.032  # grip-site height above the bowl's bottom when holding its wall


def bowl_grasp(view: SceneView, bowl: str, side: np.ndarray) -> tuple[np.ndarray, float]:
    """Grip point on the bowl's wall on ``side`` of its axis, and the yaw that clamps the wall."""
    centre = view.position(bowl)
    side = np.asarray(side, dtype=float) / np.linalg.norm(side)
    grasp = centre + np.array([side[0], side[1], 0.0]) * BOWL_RIM + [0.0, 0.0, BOWL_GRIP_Z]
    return grasp, closing_yaw(side)


def grip_rot(close: np.ndarray, finger: np.ndarray) -> np.ndarray:
    """Grip-site rotation that closes the fingers along ``close`` and points them along ``finger``.

    ``finger`` is made perpendicular to ``close``; the columns are the closing axis,
    the finger-width axis and the finger axis (the grip site's z).
    """
    x = np.asarray(close, dtype=float) / np.linalg.norm(close)
    z = np.asarray(finger, dtype=float) - np.dot(finger, x) * x
    z /= np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def leaning(front: np.ndarray, lean: float) -> np.ndarray:
    """A finger direction tilted ``lean`` rad from straight down towards -``front``."""
    back = -np.array([front[0], front[1], 0.0]) / np.hypot(front[0], front[1])
    return math.sin(lean) * back - math.cos(lean) * np.array([0.0, 0.0, 1.0])


BOWL_WALL = ((0.036, 0.004), (0.058, 0.0489))  # (radius, height) of the wall's foot and rim


def bowl_wall(
    view: SceneView, bowl: str, side: np.ndarray, height: float
) -> tuple[np.ndarray, np.ndarray]:
    """The middle of the bowl's wall at ``height`` on ``side``, and the wall's outward normal."""
    (r0, z0), (r1, z1) = BOWL_WALL
    side = np.array([side[0], side[1], 0.0]) / np.hypot(side[0], side[1])
    radius = r0 + (r1 - r0) * (height - z0) / (z1 - z0)
    flare = math.atan2(r1 - r0, z1 - z0)
    point = view.position(bowl) + radius * side + [0.0, 0.0, height]
    return point, math.cos(flare) * side - math.sin(flare) * np.array([0.0, 0.0, 1.0])


def pose_action(
    m: Motion, target: np.ndarray, rot: np.ndarray, grip: float, speed: float = 1.0
) -> np.ndarray:
    """Like ``Motion.action`` but towards any grip-site rotation ``rot``, turning at ``speed``."""
    act = m.action(target, 0.0, grip, speed)
    turn = axis_angle(rot @ m.view.eef_rot.T) / MAX_DROT
    act[3:6] = turn * min(1.0, speed / max(np.abs(turn).max(), 1e-9))
    return act


def nearer(rot: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``rot`` or that grip turned half a turn about the fingers, whichever is nearer ``current``.

    The Panda's two fingers are alike, so both are the same grasp; the nearer one asks the
    wrist for the smaller turn.
    """
    flipped = rot @ np.diag([-1.0, -1.0, 1.0])
    turn = [np.linalg.norm(axis_angle(r @ current.T)) for r in (rot, flipped)]
    return rot if turn[0] <= turn[1] else flipped


def move_pose(
    m: Motion,
    target: np.ndarray,
    rot: np.ndarray,
    *,
    grip: float | None = None,
    tol: float = 0.006,
    rot_tol: float = 0.05,
    speed: float = 1.0,
    max_steps: int = 120,
    stall: int = 0,
) -> Actions:
    """Go to ``target`` with the grip site turned to ``rot`` (to ``tol`` m and ``rot_tol`` rad).

    With ``stall``: also stop once the grip site has moved less than 1 mm in that many steps
    (held by what it carries resting on something: the bowl on a drawer's floor or front).
    """
    m.grip = m.grip if grip is None else grip
    target = np.asarray(target, dtype=float)
    trail = []
    for _ in range(max_steps):
        turn = np.linalg.norm(axis_angle(rot @ m.view.eef_rot.T))
        if np.linalg.norm(target - m.view.eef_pos) < tol and turn < rot_tol:
            return
        trail.append(m.view.eef_pos.copy())
        if stall and len(trail) > stall and np.linalg.norm(trail[-1] - trail[-1 - stall]) < 0.001:
            return
        yield pose_action(m, target, rot, m.grip, speed)


def hold_pose(m: Motion, rot: np.ndarray, steps: int, grip: float | None = None) -> Actions:
    """Stay put at rotation ``rot`` for ``steps`` steps with gripper command ``grip``."""
    m.grip = m.grip if grip is None else grip
    target = m.view.eef_pos
    for _ in range(steps):
        yield pose_action(m, target, rot, m.grip)


def body_box(view: SceneView, body: str) -> tuple[np.ndarray, np.ndarray]:
    """World-axis bounding box (lo, hi corners) of the geoms of one body, by full name."""
    model, data = view.model, view.data
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if b < 0:
        raise KeyError(f"no body named {body!r}")
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    corners = [
        data.geom_xpos[g]
        + (model.geom_aabb[g, :3] + signs * model.geom_aabb[g, 3:])
        @ data.geom_xmat[g].reshape(3, 3).T
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == b
    ]
    pts = np.vstack(corners)
    return pts.min(axis=0), pts.max(axis=0)


# Drawers of the wooden cabinet. The Panda hand is 0.2 m across its closing axis and
# 0.09 m tall, while a handle bar stands only 26 mm proud of its drawer front, 42 mm
# above the table and 70 mm below the next handle (LIBERO's cabinet and the built-in
# one, made to its size), so no grasp of the bar fits. The
# closed fingers, leaning into the front, hook over the bar instead (pull) or press on
# its face (push); the hand stays out in front, under the handle above.
HOOK_LEAN = math.radians(50)  # fingers' lean from vertical into the drawer front
FINGER_HALF = 0.0105  # half thickness of a closed Panda finger across its width
FINGER_TIP = 0.009  # fingertip beyond the grip site, along the fingers
HOOK_OVERHANG = 0.006  # how far the fingertips reach past the bar when hooked
HOOK_PRESS = 0.006  # target inside the bar while pulling: the press that keeps the hook on
PULL_SHORT = 0.001  # a pull stops at least this short of the drawer's end of travel
PULL_RISE = 0.27  # grip-site height above the table a pull towards the robot starts from
PULL_CLEAR = 0.05  # how far out in front of the hook's way in the hand turns to its pose


def drawer_rot(out: np.ndarray) -> np.ndarray:
    """Closed fingers along a drawer's handle bar, leaning into the front; width axis up-back.

    ``out`` is the direction the drawer comes out along (its front's normal).
    """
    finger = leaning(out, HOOK_LEAN)
    along = np.cross([0.0, 0.0, 1.0], out)
    rot = grip_rot(along, finger)
    return rot if rot[2, 1] > 0 else grip_rot(-along, finger)


def hook_pose(bar: Handle, rot: np.ndarray) -> np.ndarray:
    """Grip-site position with the closed fingers' underside resting on the bar's back-top."""
    width, finger = rot[:, 1], rot[:, 2]
    return bar.centre + (FINGER_HALF + bar.radius) * width - (FINGER_TIP - HOOK_OVERHANG) * finger


def pull_drawer(m: Motion, view: SceneView, cabinet: str, level: str, until: float) -> Actions:
    """Hook the closed fingertips over a drawer's handle bar and drag it out to joint ``until``.

    A drawer coming out towards the robot: the hand first goes up to ``PULL_RISE`` above
    the table (the built-in look's arm starts 16 cm lower than LIBERO's, its wrist joint 6
    near pi, where the lean into the front drives joint 7 to its end).
    """
    d = drawer(view, cabinet, level)
    until = max(until, d.travel[0] + PULL_SHORT)  # LIBERO's drawers stop at -0.16
    front = d.out
    rot = drawer_rot(front)
    width, finger = rot[:, 1], rot[:, 2]
    if abs(front[0]) >= 0.5:  # towards the robot: first up, the wrist away from its fold
        up = max(view.eef_pos[2], TABLE_TOP_Z + PULL_RISE)
        yield from m.move([*view.eef_pos[:2], up], grip=CLOSE, speed=0.6, tol=0.01)
    out = view.eef_pos + 0.08 * front + [0.0, 0.0, 0.04]  # first away from the handles
    yield from m.move(out, grip=CLOSE, speed=0.6, tol=0.02)
    above = hook_pose(d.handle(view), rot) + 0.008 * width
    # turn the hand out in front of the handle: turning on the way lets the built-in look's
    # arm drift in, its fingertips behind a handle above (70 mm apart, as LIBERO's)
    clear = above - 0.08 * finger + PULL_CLEAR * front
    clear[2] = max(clear[2], view.eef_pos[2])
    yield from move_pose(m, clear, rot, speed=0.6, tol=0.01, max_steps=150)
    yield from move_pose(m, above - 0.08 * finger, rot, speed=0.5, tol=0.006, max_steps=150)
    yield from move_pose(m, above, rot, speed=0.25, tol=0.003)
    hooked = hook_pose(d.handle(view), rot) - HOOK_PRESS * width
    yield from move_pose(m, hooked, rot, speed=0.2, tol=0.003, max_steps=20)
    for _ in range(300):
        if view.joint(d.region, "open") < until:
            break
        target = hook_pose(d.handle(view), rot) - HOOK_PRESS * width + 0.02 * front
        yield pose_action(m, target, rot, m.grip, 0.3)
    yield from move_pose(m, view.eef_pos + 0.02 * width, rot, speed=0.3, tol=0.005, max_steps=20)
    yield from move_pose(m, view.eef_pos - 0.06 * finger, rot, speed=0.5, tol=0.01)


def push_drawer(m: Motion, view: SceneView, cabinet: str, level: str, until: float) -> Actions:
    """Press the closed fingertips on a drawer's handle bar from the front, push it to ``until``."""
    d = drawer(view, cabinet, level)
    front = d.out
    if abs(front[0]) >= 0.5:  # towards the robot: upright closed fingers against the bar
        yield from push_upright(m, view, d, until)
        return
    rot = drawer_rot(front)
    finger = rot[:, 2]
    bar = d.handle(view)
    touch = bar.centre - (bar.radius + FINGER_TIP) * finger  # fingertips square on the bar
    m.grip = CLOSE
    ready = touch - 0.06 * finger
    yield from move_pose(m, ready + [0.0, 0.0, 0.05], rot, speed=0.6, tol=0.01, max_steps=150)
    yield from move_pose(m, ready, rot, speed=0.5, tol=0.006)
    yield from move_pose(m, touch - 0.01 * finger, rot, speed=0.3, tol=0.003)
    for _ in range(300):
        if view.joint(d.region, "open") > until:
            break
        centre = d.handle(view).centre
        target = centre - (bar.radius + FINGER_TIP) * finger - 0.03 * front
        yield pose_action(m, target, rot, m.grip, 0.3)
    yield from move_pose(m, view.eef_pos - 0.08 * finger, rot, speed=0.5, tol=0.01)


PUSH_LEAN = math.radians(15)  # forward lean of the fingers pushing a robot-facing drawer shut


def push_upright(m: Motion, view: SceneView, d: Drawer, until: float) -> Actions:
    """Push a drawer that comes out towards the robot shut with the closed fingers.

    The fingers come down on the robot's side of the handle bar, their flat side to it,
    leaning ``PUSH_LEAN`` into the front (upright, the wrist above them meets the fronts
    above 2-3 cm before this one is shut: LIBERO's stalled at -0.03, the built-in one at
    -0.02; at 30 degrees the built-in arm's forearm meets the top drawer's handle),
    and push along the drawer's way in until its joint reads above ``until``.
    """
    bar = d.handle(view)
    along = np.cross([0.0, 0.0, 1.0], d.out)  # close along the bar
    rot = nearer(grip_rot(along, leaning(d.out, PUSH_LEAN)), view.eef_rot)
    off = bar.radius + FINGER_HALF / math.cos(PUSH_LEAN) + 0.004
    touch = bar.centre + off * d.out
    m.grip = CLOSE
    yield from move_pose(m, [*view.eef_pos[:2], touch[2] + 0.12], rot, speed=0.6, tol=0.02)
    yield from move_pose(m, touch + 0.03 * d.out + [0.0, 0.0, 0.08], rot, speed=0.6, tol=0.01)
    yield from move_pose(m, touch + 0.03 * d.out, rot, speed=0.4, tol=0.006)
    for _ in range(300):
        if view.joint(d.region, "open") > until:
            break
        target = d.handle(view).centre + off * d.out - 0.03 * d.out
        yield pose_action(m, target, rot, m.grip, 0.3)
    away = view.eef_pos + 0.04 * d.out + [0.0, 0.0, 0.08]
    yield from move_pose(m, away, rot, speed=0.5, tol=0.01)


BOWL_LEAN = math.radians(25)  # lean of a bowl grip near the cabinet: keeps the forearm off its top
BOWL_GRIP_HEIGHT = 0.038  # grip height on the bowl's wall above its bottom
BOWL_INSET = (0.072, 0.055)  # bowl centre in a drawer: behind its front's inside face, and aside
BOWL_RIM_CLEAR = 0.067  # bowl rim radius plus margin, kept from the handle above the drawer
RIM_MARGIN = 0.006  # the margin (the built-in bowl's rim radius is 0.061)
UNDER_MARGIN = 0.004  # bowl rim below the handle above, bowl bottom above the front, when tight
BOWL_DROP = 0.012  # release height of the bowl's bottom above the drawer floor
BOWL_UNDER = 0.015  # bowl bottom below the drawer front's top while it slides in under the handle
BOWL_CARRY = 0.09  # carry height of the bowl above where it comes down into the drawer
BOWL_CARRY_OUT = 0.03  # the bowl comes down this far out in front of its way in, then in
STALL = 15  # steps without progress that end a waypoint of the bowl's way into a drawer
ABOVE = {"bottom": "middle", "middle": "top"}  # the drawer whose handle hangs over each drawer


def rim_clear(view: SceneView, bowl: str) -> float:
    """The bowl's rim radius (half its collision box's width) plus ``RIM_MARGIN``."""
    lo, hi = instance_box(view, bowl)
    return float(max(hi[:2] - lo[:2])) / 2 + RIM_MARGIN


def drawer_path(
    view: SceneView,
    cabinet: str,
    level: str,
    clear: float = BOWL_RIM_CLEAR,
    bowl_height: float = 0.0,
) -> list[np.ndarray]:
    """Bowl-bottom waypoints into an open drawer: in over its front, low under the handle above.

    The bowl comes down where its rim stays clear of the next drawer's handle, to just
    below the top of the drawer front, then slides back into place and down to the floor.
    The spot is ``BOWL_INSET`` behind the front's inside face and aside of the region's
    centre, towards the agent-view camera (+x) or, for a drawer coming out along x, +y.
    Where the gap between the front and the handle above is narrower than the bowl plus
    margins (LIBERO's drawers: 10 cm for an 11 cm bowl), the bowl comes down in the middle
    of the gap, above the front first, then low enough for its rim (``bowl_height`` above its
    bottom) to pass under the handle, and only then slides back.
    """
    d = drawer(view, cabinet, level)
    front = d.out
    centre, _, half = view.site(d.region)
    inner = centre + front * region_half(view, d.region, front)  # inside face of the front
    aside = np.cross([0.0, 0.0, 1.0], front)
    aside *= 1.0 if (aside[0] if abs(aside[0]) > 0.5 else aside[1]) > 0 else -1.0
    room = region_half(view, d.region, aside) - clear  # rim kept off the side wall
    spot = inner - front * BOWL_INSET[0] + aside * min(BOWL_INSET[1], max(room, 0.0))
    spot[2] = centre[2] - region_half(view, d.region, np.array([0.0, 0.0, 1.0])) + BOWL_DROP
    entry = spot
    low_z = d.top(view) - BOWL_UNDER
    tight = False
    if level in ABOVE:
        handle = drawer(view, cabinet, ABOVE[level]).handle(view)
        gap = np.dot(handle.centre - inner, -front) - handle.radius
        reach = max(gap - clear, gap / 2)
        entry = spot + front * max(0.0, np.dot(spot - inner, -front) - reach)
        under = handle.centre[2] - handle.radius - bowl_height - UNDER_MARGIN
        if under < low_z:
            low_z, tight = max(under, spot[2]), True
    low = np.array([0.0, 0.0, low_z - spot[2]])
    if tight:
        over = np.array([0.0, 0.0, d.top(view) + UNDER_MARGIN - spot[2]])
        return [entry + over, entry + low, spot + low, spot]
    return [entry + low, spot + low, spot]


def bowl_into_drawer(m: Motion, view: SceneView, bowl: str, cabinet: str, level: str) -> Actions:
    """Grip the bowl's wall, lower the bowl into an open drawer's front part.

    A drawer coming out sideways (the cabinet turned to face -y): the bowl's -x wall,
    the fingers leaning away from the drawer (the forearm stays off the cabinet's top).
    A drawer coming out towards the robot: the bowl's -y wall with upright fingers that
    close along y as they did on the handle bar (of the two alike grips, the one nearer
    the hand's turn: a 90 degree turn of the wrist there, near its fold, winds joints 5
    and 7 to their ends in the built-in look); the bowl comes down in front of the cabinet.
    """
    front = drawer(view, cabinet, level).out
    lean = BOWL_LEAN if abs(front[0]) < 0.5 else 0.0
    side = np.array([-1.0, 0.0]) if lean else np.array([0.0, -1.0])
    grasp, normal = bowl_wall(view, bowl, side, BOWL_GRIP_HEIGHT)
    rot = grip_rot(normal, leaning(front, lean))
    if not lean:  # the hand closes along the bar it just pulled: no turn of the wrist
        rot = nearer(rot, view.eef_rot)
    above = grasp + [0.0, 0.0, 0.10]
    if lean == 0.0:  # first up, clear of the drawer just pulled, then turn on the way over
        yield from m.move([*view.eef_pos[:2], above[2] + 0.05], grip=OPEN, speed=0.6, tol=0.02)
        way = (view.eef_pos + above) / 2 + [0.0, 0.0, 0.05]
        yield from move_pose(m, way, rot, speed=0.6, tol=0.02, max_steps=100)
    yield from move_pose(m, above, rot, grip=OPEN, speed=0.8, tol=0.01, max_steps=150)
    yield from move_pose(m, grasp, rot, speed=0.4, tol=0.004)
    yield from hold_pose(m, rot, 14, CLOSE)
    yield from move_pose(m, grasp + [0.0, 0.0, 0.06], rot, speed=0.5, tol=0.01)
    hold = view.eef_pos - view.position(bowl)  # as the bowl actually hangs in the fingers
    lo, hi = instance_box(view, bowl)
    bowl_path = drawer_path(view, cabinet, level, rim_clear(view, bowl), float(hi[2] - lo[2]))
    path = [p + hold for p in bowl_path]
    # carried in front of the drawer's way in, so its rim passes no handle above on the way
    path.insert(0, path[0] + BOWL_CARRY_OUT * front)
    carry = path[0] + [0.0, 0.0, BOWL_CARRY]
    lift = view.eef_pos + [0.0, 0.0, carry[2] - view.eef_pos[2]]
    yield from move_pose(m, lift, rot, speed=0.6, tol=0.01)
    yield from move_pose(m, carry, rot, speed=0.8, tol=0.01, max_steps=150)
    for waypoint in path:
        yield from move_pose(m, waypoint, rot, speed=0.4, tol=0.005, stall=STALL)
    yield from hold_pose(m, rot, 10, OPEN)
    yield from move_pose(m, view.eef_pos - 0.08 * rot[:, 2], rot, speed=0.5, tol=0.01)
