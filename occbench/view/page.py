"""What every occbench 3D page has: a viser server, the scene, its cameras, a command queue.

GUI callbacks run on viser's threads; the simulation belongs to the thread that runs
the page. Callbacks therefore only queue commands (``post``), and ``run`` executes them
between frames, so physics, rendering and pose updates never race. Build, run and
close a page in one thread: its offscreen GL context is current in the thread that
made it.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from occbench.view import HOST, PORT
from occbench.view.cameras3d import CameraRig, measure, visibility_api
from occbench.view.errors import ViewError
from occbench.view.scene3d import SceneDrawing, frame_table, objects_markdown

WRIST = "robot0_eye_in_hand"
SHOWN_NAMES = {WRIST: "wrist"}


def start_server(host: str, port: int) -> Any:
    """A viser server on ``host:port`` (the next free port when it is taken)."""
    import viser

    try:
        return viser.ViserServer(host=host, port=port, verbose=False)
    except OSError as exc:
        raise ViewError(f"cannot serve on {host}:{port} ({exc}); pass --port") from None


class ScenePage:
    """An env's scene on a viser page: bodies, camera frusta with images and visible fractions.

    Args:
        env: an ``OccEnv`` (its model and data are read; the page's thread owns them).
        cameras: MuJoCo camera names drawn as frusta.
        server: a viser server (started on ``host:port`` when None).
        robot_look: the robot's look in the 3D view.
        image_size: size of the frusta's images and of the visibility renders.
    """

    def __init__(
        self,
        env: Any,
        cameras: Sequence[str],
        *,
        server: Any = None,
        host: str = HOST,
        port: int = PORT,
        robot_look: str = "simple",
        image_size: int = 128,
    ) -> None:
        self.env = env
        self.server = server if server is not None else start_server(host, port)
        self._own_server = server is None
        self.image_size = image_size
        self.cameras = tuple(cameras)
        self.cue, self.target = self._critical()
        highlight = self.target.geoms if self.target is not None else ()
        self.drawing = SceneDrawing(
            self.server, env.model, robot_look=robot_look, highlight=highlight
        )
        self.rig = CameraRig(self.server, env.model, self.cameras)
        frame_table(self.server)
        self._commands: queue.Queue[Callable[[], None]] = queue.Queue()
        self._stop = threading.Event()
        self.clients = 0
        self.server.on_client_connect(self._connected)
        self.server.on_client_disconnect(self._disconnected)
        with self.server.gui.add_folder("Scene"):
            self.highlight_box = self.server.gui.add_checkbox("Highlight critical cue", True)
            self.images_box = self.server.gui.add_checkbox("Camera images", True)
            self.visibility_md = self.server.gui.add_markdown("")
            self.objects_md = self.server.gui.add_markdown(
                objects_markdown(env.scene.index, self.cue)
            )
        self.highlight_box.on_update(lambda _e: self.post(self._toggle_highlight))
        self.images_box.on_update(lambda _e: self.post(self.refresh_cameras))

    @property
    def url(self) -> str:
        """Where the page is served."""
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def _critical(self) -> tuple[str, Any]:
        try:
            vis = visibility_api()
            target = vis.targets_of(self.env)[0]
        except Exception:  # noqa: BLE001  (a task without a cue line is still worth looking at)
            return "", None
        return target.name, target

    def _connected(self, _client: Any) -> None:
        self.clients += 1

    def _disconnected(self, _client: Any) -> None:
        self.clients = max(0, self.clients - 1)

    def _toggle_highlight(self) -> None:
        self.drawing.set_highlight(bool(self.highlight_box.value))

    def post(self, command: Callable[[], None]) -> None:
        """Run ``command`` on the page's thread before its next frame."""
        self._commands.put(command)

    def show_state(self, cameras: bool = True) -> None:
        """Push the current state: body poses, frusta, and (``cameras``) images and fractions."""
        self.drawing.update(self.env.data)
        self.rig.update_poses(self.env.data)
        if cameras:
            self.refresh_cameras()

    def refresh_cameras(self) -> None:
        """Render every frustum's image and measure the cue's visible fraction in each."""
        data = self.env.data
        if self.images_box.value:
            images = self.env.renderer.render(data, self.cameras, self.image_size)
            self.rig.set_images(images)
        if self.target is None:
            self.visibility_md.content = "no critical cue on this task's sheet"
            return
        fractions = measure(self.env.renderer, data, self.cameras, self.target, self.image_size)
        self.rig.set_fractions(fractions, self.cue)
        rows = "\n".join(f"| {SHOWN_NAMES.get(c, c)} | {f:.2f} |" for c, f in fractions.items())
        self.visibility_md.content = (
            f"Visible fraction of **{self.cue}**\n\n| camera | visible |\n|---|---|\n{rows}"
        )

    def tick(self) -> None:
        """One frame of the page's own work (playback); subclasses override."""

    def run(self, seconds: float | None = None, period: float = 0.01) -> None:
        """Serve until ``stop()``, Ctrl-C, or ``seconds`` have passed."""
        end = None if seconds is None else time.monotonic() + seconds
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            self.run_pending()
            self.tick()
            time.sleep(period)

    def run_pending(self) -> None:
        """Execute the commands the GUI queued."""
        while True:
            try:
                command = self._commands.get_nowait()
            except queue.Empty:
                return
            command()

    def stop(self) -> None:
        """Make ``run`` return."""
        self._stop.set()

    def close(self) -> None:
        """Stop the server (if this page started it) and free the env (GL contexts included).

        Call it from the thread that built and ran the page: a GL context belongs to one
        thread.
        """
        self.stop()
        if self._own_server:
            self.server.stop()
        self.env.close()


def scene_cameras(model: Any, wanted: Sequence[str] | None = None) -> list[str]:
    """The model's cameras to draw: ``wanted``, or every camera but robosuite's robot view."""
    import mujoco

    names = [model.camera(i).name for i in range(model.ncam)]
    if wanted is not None:
        missing = [c for c in wanted if c not in names]
        if missing:
            raise ViewError(f"no cameras {missing} in the scene; it has {names}")
        return list(wanted)
    return [n for n in names if n != "robot0_robotview" and mujoco is not None]


def as_uint8(image: np.ndarray) -> np.ndarray:
    """An image as contiguous uint8 RGB."""
    return np.ascontiguousarray(np.asarray(image, dtype=np.uint8)[..., :3])
