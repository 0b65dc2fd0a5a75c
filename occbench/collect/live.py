"""The live view: the camera images and the success sub-goals while an episode runs.

Where it goes depends on what the session has: a viser page (the ``web`` device's
own, or one of its own on 127.0.0.1, ``--view web``), an OpenCV window when a display
exists, or else a one-line status in the terminal. The viser page draws the scene in
3D (``occbench.view.scene3d``: the robot and every object, posed live; the task's
critical cue in magenta and named) beside the two camera images and the sub-goals.
Views see each control step through ``on_step`` (the recorder's step sink) and are
told about episodes through ``status``.
"""

from __future__ import annotations

import os
import re
import sys
from typing import IO, Any, Protocol

import numpy as np

from occbench.collect.recorder import StepInfo
from occbench.view import HOST, PORT

VIEWS = ("auto", "viser", "web", "window", "terminal", "none")
"""``web`` is ``viser``: the same page, by the name the web device has."""


class LiveView(Protocol):
    """Shows each control step."""

    def on_step(self, step: StepInfo) -> None:
        """Show one control step."""
        ...

    def status(self, text: str) -> None:
        """Show a line about the session (episode started, kept, discarded)."""
        ...

    def close(self) -> None:
        """Take the view down."""
        ...


def _goal_line(step: StepInfo) -> str:
    marks = " ".join(f"{'+' if ok else '-'}{name}" for name, ok in step.subgoals.items())
    return f"step {step.step:4d}  success held {step.streak}/{step.hold_steps}  {marks}"


class NoView:
    """Shows nothing."""

    def on_step(self, step: StepInfo) -> None:
        """Nothing."""

    def status(self, text: str) -> None:
        """Nothing."""

    def close(self) -> None:
        """Nothing."""


class StatusLine:
    """One line in the terminal, rewritten in place every few steps.

    When the stream is not a terminal (a log file, a pipe) there is no rewriting: a
    line of its own every ``log_every`` steps, and each status line, without escape codes.
    """

    def __init__(self, stream: IO[str] | None = None, every: int = 5, log_every: int = 20) -> None:
        from occbench.progress import is_terminal

        self.stream = stream or sys.stderr
        self.every = every
        self.log_every = log_every
        self.terminal = is_terminal(self.stream)

    def on_step(self, step: StepInfo) -> None:
        """Rewrite the line (in a log: write one every ``log_every`` steps)."""
        if not self.terminal:
            if step.step % self.log_every == 0:
                self.stream.write(_goal_line(step) + "\n")
                self.stream.flush()
            return
        if step.step % self.every == 0 or step.streak:
            self.stream.write("\r\x1b[K" + _goal_line(step))
            self.stream.flush()

    def status(self, text: str) -> None:
        """A line of its own."""
        self.stream.write(("\r\x1b[K" if self.terminal else "") + text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        if self.terminal:
            self.stream.write("\n")
            self.stream.flush()


class WindowView:
    """An OpenCV window: the cameras side by side, the sub-goals written under them."""

    TITLE = "occbench collect"

    def __init__(self, cameras: tuple[str, ...], scale: int = 3) -> None:
        import cv2

        self.cv2 = cv2
        self.cameras = cameras
        self.scale = scale
        cv2.namedWindow(self.TITLE, cv2.WINDOW_AUTOSIZE)
        self._status = ""

    def on_step(self, step: StepInfo) -> None:
        """Draw the step."""
        cv2 = self.cv2
        row = np.concatenate([step.observation[c] for c in self.cameras], axis=1)
        row = np.repeat(np.repeat(row, self.scale, axis=0), self.scale, axis=1)
        panel = np.full((60, row.shape[1], 3), 255, np.uint8)
        image = np.ascontiguousarray(np.concatenate([row, panel], axis=0)[:, :, ::-1])
        cv2.putText(
            image,
            _goal_line(step)[:90],
            (6, row.shape[0] + 22),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (0, 0, 0),
            1,
            cv2.LINE_AA,
        )
        cv2.putText(
            image,
            self._status[:90],
            (6, row.shape[0] + 46),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (90, 90, 90),
            1,
            cv2.LINE_AA,
        )
        cv2.imshow(self.TITLE, image)
        cv2.waitKey(1)

    def status(self, text: str) -> None:
        """Shown under the sub-goals."""
        self._status = text

    def close(self) -> None:
        """Close the window."""
        self.cv2.destroyWindow(self.TITLE)


def critical_cue(env: Any) -> tuple[str, tuple[int, ...]]:
    """The task's critical cue (its name, its geoms), or ``("", ())`` for a task without one."""
    from occbench.view.cameras3d import visibility_api

    try:
        target = visibility_api().targets_of(env)[0]
    except Exception:  # noqa: BLE001  (a task without a cue line is still collected)
        return "", ()
    return str(target.name), tuple(int(g) for g in target.geoms)


class ViserView:
    """The scene in 3D, the cameras and the sub-goals on a viser page (the web device's, or new).

    Args:
        cameras: the cameras whose images are shown.
        server: the web device's server (None: start one on ``host:port``).
        host: address of a server started here.
        port: its port (the next free one if taken).
        jpeg_quality: of the camera images sent.
        env: the session's env; when given, its scene is drawn in 3D and posed every step.
        robot_look: the robot's look in the 3D view.
    """

    def __init__(
        self,
        cameras: tuple[str, ...],
        server: Any = None,
        host: str = HOST,
        port: int = PORT,
        jpeg_quality: int = 80,
        env: Any = None,
        robot_look: str = "simple",
    ) -> None:
        import viser

        self._own = server is None
        self.server = server or viser.ViserServer(host=host, port=port, verbose=False)
        self.url = f"http://{host}:{self.server.get_port()}"
        self.env = env
        self.drawing: Any = None
        self.cue = ""
        if env is not None:
            from occbench.view.scene3d import SceneDrawing, frame_table, objects_markdown

            self.cue, cue_geoms = critical_cue(env)
            self.drawing = SceneDrawing(
                self.server, env.model, robot_look=robot_look, highlight=cue_geoms
            )
            self.drawing.update(env.data, force=True)
            frame_table(self.server)
        blank = np.zeros((8, 8, 3), np.uint8)
        with self.server.gui.add_folder("Live view"):
            if self.cue:
                self.server.gui.add_markdown(f"Critical cue: **{self.cue}** (drawn in magenta)")
            self._status = self.server.gui.add_markdown("waiting for the first episode")
            self._images = {
                c: self.server.gui.add_image(
                    blank, label=c, format="jpeg", jpeg_quality=jpeg_quality
                )
                for c in cameras
            }
            self._goals = self.server.gui.add_markdown("")
            if env is not None:
                self.server.gui.add_markdown(objects_markdown(env.scene.index, self.cue))

    def on_step(self, step: StepInfo) -> None:
        """Pose the scene, send the images and the sub-goals (one batched message)."""
        goals = "  \n".join(f"{'✅' if ok else '⬜'} `{n}`" for n, ok in step.subgoals.items())
        with self.server.atomic():
            if self.drawing is not None:
                self.drawing.update(self.env.data)
            for cam, handle in self._images.items():
                handle.image = step.observation[cam]
            self._goals.content = (
                f"step {step.step}, success held {step.streak}/{step.hold_steps}  \n{goals}"
            )

    def status(self, text: str) -> None:
        """Shown above the images."""
        self._status.content = text

    def close(self) -> None:
        """Stop the server if this view started it."""
        if self._own:
            self.server.stop()


def has_display() -> bool:
    """Whether a window can be opened (an X or Wayland display, and OpenCV with a GUI)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return False
    try:
        import cv2
    except ImportError:
        return False
    gui = re.search(r"GUI:\s*(\S+)", cv2.getBuildInformation())
    return gui is not None and gui.group(1).upper() != "NONE"


def open_view(
    kind: str,
    cameras: tuple[str, ...],
    *,
    server: Any = None,
    port: int = PORT,
    stream: IO[str] | None = None,
    env: Any = None,
) -> LiveView:
    """The live view of ``kind`` (``auto``: the device's page, else a window, else a line).

    ``env``: the session's env, drawn in 3D on a viser page.
    """
    if kind not in VIEWS:
        raise ValueError(f"unknown live view {kind!r}; one of {', '.join(VIEWS)}")
    if kind == "auto":
        kind = "viser" if server is not None else "window" if has_display() else "terminal"
    if kind in ("viser", "web"):
        return ViserView(cameras, server=server, port=port, env=env)
    if kind == "window":
        if not has_display():
            raise ValueError("no display for a window here; use --view viser or --view terminal")
        return WindowView(cameras)
    if kind == "terminal":
        return StatusLine(stream)
    return NoView()
