"""Teleoperation from a browser page served by viser (127.0.0.1 by default).

The page shows the gripper's current pose and a gizmo: drag or rotate the gizmo to
where the gripper should go. Each control step the action is the difference between
the gizmo's pose and the gripper's, in units of the largest OSC_POSE step (0.05 m,
0.5 rad), clipped to [-1, 1], so the arm follows the gizmo at up to full speed.
Buttons: gripper (open / close), keep, discard, restart, quit. The live view
(``occbench.collect.live.ViserView``) adds the scene in 3D (robot and objects, posed
every step), the camera images and the sub-goals to the same page.

Nothing steps while no browser tab is connected, nor while the operator is idle:
``read()`` waits until a tab is connected and the operator is driving, that is
dragging the gizmo, within ``drive_window_s`` of the last drag or button, or with
the "Run" checkbox ticked (run mode: step at 20 Hz without touching anything).
An open tab left alone adds no steps to the episode, so a page that takes a minute
to load does not leave thousands of idle frames behind. The page says which it is
(``stepping`` or ``paused``).
Reloading the page or opening more tabs is safe: viser sends each new tab the whole
scene and every control's state.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import mujoco
import numpy as np

from occbench.collectors.base import (
    DISCARD,
    KEEP,
    QUIT,
    RESET,
    DeviceError,
    DeviceInput,
    GripperToggle,
)
from occbench.protocol import EpisodeContext
from occbench.scene.view import SceneView
from occbench.view import HOST, PORT

MAX_STEP_M = 0.05
MAX_STEP_RAD = 0.5
BUTTONS = (
    ("gripper", "Gripper open / close"),
    (KEEP, "Keep episode"),
    (DISCARD, "Discard episode"),
    (RESET, "Restart episode"),
    (QUIT, "Quit session"),
)


def pose_delta(
    target_pos: np.ndarray, target_wxyz: np.ndarray, pos: np.ndarray, rot: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Translation and rotation vector (axis * angle, world frame) from a pose to a target."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=np.float64).reshape(9))
    inverse = np.empty(4)
    mujoco.mju_negQuat(inverse, quat)
    delta = np.empty(4)
    target = np.asarray(target_wxyz, dtype=np.float64)
    mujoco.mju_mulQuat(delta, target / np.linalg.norm(target), inverse)
    if delta[0] < 0:  # the shorter way round
        delta = -delta
    rotvec = np.empty(3)
    mujoco.mju_quat2Vel(rotvec, delta, 1.0)
    return np.asarray(target_pos, dtype=np.float64) - pos, rotvec


class WebDevice:
    """A viser page: a gizmo for the gripper's target pose and buttons."""

    @dataclass(frozen=True)
    class Config:
        """Web page options.

        Attributes:
            host: address to serve on (127.0.0.1: this machine only; reach it from
                elsewhere through an SSH tunnel, ``ssh -L 8080:127.0.0.1:8080``).
            port: port to serve on (the next free one if taken).
            gain: how fast the arm closes the gap to the gizmo (1: at most one full step).
            wait_for_client: hold the control loop while no browser tab is connected.
            drive_window_s: seconds after the last drag or button during which the loop
                steps (0: only while dragging or with "Run" ticked).
            wait_for_input: hold the control loop while the operator is idle (False: step
                whenever a tab is connected, as before).
        """

        host: str = HOST
        port: int = PORT
        gain: float = 1.0
        wait_for_client: bool = True
        drive_window_s: float = 1.5
        wait_for_input: bool = True

    paced: ClassVar[bool] = True

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()
        self.server: Any = None
        self._gizmo: Any = None
        self._eef: Any = None
        self._view: SceneView | None = None
        self._lock = threading.Lock()
        self._pressed: set[str] = set()
        self._gripper = GripperToggle()
        self.buttons: dict[str, Any] = {}
        self.run_box: Any = None
        self._stepping_md: Any = None
        self._dragging = False
        self._last_input = -float("inf")
        self._shown_state = ""

    @property
    def url(self) -> str:
        """Where the page is served."""
        if self.server is None:
            return ""
        return f"http://{self.config.host}:{self.server.get_port()}"

    def open(self) -> None:
        """Start the page's server and build its scene and controls."""
        try:
            import viser
        except ImportError as exc:
            raise DeviceError(f"web: viser is missing ({exc}); pip install viser") from None
        try:
            self.server = viser.ViserServer(
                host=self.config.host, port=self.config.port, verbose=False
            )
        except OSError as exc:
            raise DeviceError(
                f"web: cannot serve on {self.config.host}:{self.config.port} ({exc}); "
                "pass --device-arg port=<another port>"
            ) from None
        scene = self.server.scene
        self._eef = scene.add_frame("/gripper", axes_length=0.08, axes_radius=0.004)
        self._gizmo = scene.add_transform_controls("/target", scale=0.2)
        self._gizmo.on_update(self._gizmo_moved)
        with self.server.gui.add_folder("Controls"):
            self._stepping_md = self.server.gui.add_markdown("paused: waiting for input")
            self.run_box = self.server.gui.add_checkbox("Run (step without input)", False)
            for name, label in BUTTONS:
                button = self.server.gui.add_button(label)
                button.on_click(lambda _event, name=name: self.press(name))
                self.buttons[name] = button

    def _gizmo_moved(self, event: Any) -> None:
        """The operator grabbed, moved or released the gizmo (viser's threads)."""
        with self._lock:
            self._dragging = getattr(event, "phase", "update") != "end"
            self._last_input = time.monotonic()

    def driving(self) -> bool:
        """Whether the operator drives now: dragging, a recent input, or "Run" ticked."""
        if not self.config.wait_for_input:
            return True
        if self.run_box is not None and bool(self.run_box.value):
            return True
        with self._lock:
            recent = time.monotonic() - self._last_input <= self.config.drive_window_s
            return self._dragging or recent or bool(self._pressed)

    def _show_stepping(self, state: str) -> None:
        if state != self._shown_state and self._stepping_md is not None:
            self._stepping_md.content = state
            self._shown_state = state

    def wait_for_input(self, poll_s: float = 0.02) -> float:
        """Block until the operator drives (or no tab is left: then wait for one); seconds."""
        start = time.monotonic()
        while not self.driving():
            self._show_stepping("**paused**: drag the gizmo, press a button or tick Run")
            if self.config.wait_for_client and self.clients == 0:
                self.wait_for_client()
            time.sleep(poll_s)
        self._show_stepping("**stepping**")
        return time.monotonic() - start

    def usage(self) -> str:
        """Where to point the browser."""
        return (
            f"web: open {self.url} and drag the gizmo where the gripper should go; "
            "buttons: gripper, keep, discard, restart, quit; it steps only while you drive "
            "(or with Run ticked)"
        )

    def press(self, name: str) -> None:
        """A button was pressed (called from viser's threads, or directly)."""
        with self._lock:
            self._pressed.add(name)
            self._last_input = time.monotonic()

    def reset(self, episode: EpisodeContext) -> None:
        """Put the gizmo on the gripper; gripper open."""
        self._view = episode.view
        self._gripper.reset()
        with self._lock:
            self._pressed.clear()
            self._dragging, self._last_input = False, -float("inf")  # a new episode waits
        self.set_target(episode.view.eef_pos, self._eef_wxyz(episode.view))

    def set_target(self, position: np.ndarray, wxyz: np.ndarray) -> None:
        """Move the gizmo (what dragging it in the page does)."""
        self._gizmo.position = tuple(float(v) for v in position)
        self._gizmo.wxyz = tuple(float(v) for v in wxyz)

    @staticmethod
    def _eef_wxyz(view: SceneView) -> np.ndarray:
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, view.eef_rot.reshape(9))
        return quat

    @property
    def clients(self) -> int:
        """Browser tabs connected now."""
        return len(self.server.get_clients()) if self.server is not None else 0

    def wait_for_client(self, poll_s: float = 0.05) -> float:
        """Block until a tab is connected (Ctrl-C still interrupts); seconds waited."""
        start = time.monotonic()
        while self.config.wait_for_client and self.clients == 0:
            time.sleep(poll_s)
        return time.monotonic() - start

    def read(self) -> DeviceInput:
        """The step towards the gizmo, and the buttons pressed since the last step.

        Waits first while no browser tab is connected or the operator is idle.
        """
        if self._view is None:
            raise DeviceError("web: read() before reset()")
        self.wait_for_client()
        self.wait_for_input()
        with self._lock:
            pressed, self._pressed = self._pressed, set()
        if "gripper" in pressed:
            self._gripper.toggle()
        pos, rot = self._view.eef_pos, self._view.eef_rot
        self._eef.position = tuple(float(v) for v in pos)
        self._eef.wxyz = tuple(float(v) for v in self._eef_wxyz(self._view))
        target_pos = np.asarray(self._gizmo.position, dtype=np.float64)
        target_wxyz = np.asarray(self._gizmo.wxyz, dtype=np.float64)
        dpos, drot = pose_delta(target_pos, target_wxyz, pos, rot)
        action = np.zeros(7)
        action[:3] = self.config.gain * dpos / MAX_STEP_M
        action[3:6] = self.config.gain * drot / MAX_STEP_RAD
        action[6] = self._gripper.value
        raw = {
            "target_position": target_pos.tolist(),
            "target_wxyz": target_wxyz.tolist(),
            "buttons": sorted(pressed),
        }
        return DeviceInput(np.clip(action, -1.0, 1.0), frozenset(pressed - {"gripper"}), raw)

    def close(self) -> None:
        """Stop the server."""
        if self.server is not None:
            self.server.stop()
            self.server = None
