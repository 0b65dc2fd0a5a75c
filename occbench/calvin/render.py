"""One CALVIN frame re-rendered: restore it, render every camera, check it against the record.

For each frame the scene is restored from its ``robot_obs`` and ``scene_obs`` (no
physics), the ring cameras are rendered, and the state is read back: the arm joints,
the gripper opening and every ``scene_obs`` entry must equal the recorded ones
within ``tolerance`` (CALVIN's recorded TCP fields lag the joints by one substep, so
they are reported, not checked). On request the static camera is re-rendered too and
compared with the recorded ``rgb_static``: PSNR per frame (held to ``MIN_PSNR`` but on
the frames named unreproducible), whether it is bit for bit, and its sha256.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from occbench.calvin.cameras import BulletCamera
from occbench.calvin.scene import ARM_JOINTS, GRIPPER_WIDTH, TCP, CalvinScene
from occbench.calvin.source import CalvinFrame
from occbench.dataset.sidecar import image_sha256

MIN_PSNR = 30.0
"""dB: the floor a re-rendered static frame is held to against the recorded one under
--verify. CALVIN's datarenderer steps physics once after restoring a state and before
rendering it, so no restore from the stored vectors draws the recorded image exactly;
CALVIN's own restore, which occbench's equals bit for bit, stays above this floor on
splits made by CALVIN's recorder and datarenderer (36.7 dB at worst seen, median about
47), but for the frames ``occbench.calvin.recorded`` names."""
TOLERANCE = 1e-5
"""The largest difference allowed between a restored and a recorded joint or scene entry."""


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio of two uint8 images in dB (inf when equal)."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0.0 else 10.0 * math.log10(255.0**2 / mse)


@dataclass
class FrameCheck:
    """How one restored frame compares with its record.

    Attributes:
        state_error: largest |restored - recorded| over the arm joints, the gripper
            opening and ``scene_obs``.
        tcp_error: the same over the TCP fields (reported only).
        static_psnr: the re-rendered static frame against ``rgb_static`` (None: not checked).
        static_exact: whether it is bit for bit (None: not checked).
        static_sha256: the re-rendered static frame's sha256 (None: not checked).
    """

    state_error: float
    tcp_error: float
    static_psnr: float | None = None
    static_exact: bool | None = None
    static_sha256: str | None = None


@dataclass
class EpisodeChecks:
    """The worst of an episode's frame checks, and where it happened."""

    frames: int = 0
    state_error: float = 0.0
    state_error_frame: int = -1
    tcp_error: float = 0.0
    static_psnr_min: float | None = None
    static_psnr_frame: int = -1
    static_exact_frames: int = 0
    checked_static: bool = False
    static_psnr: list[float] = field(default_factory=list)
    static_sha256: list[str] = field(default_factory=list)
    unreproducible: list[dict] = field(default_factory=list)

    def add(self, frame: int, check: FrameCheck, unreproducible: str | None = None) -> None:
        """Fold one frame's check in; ``unreproducible``: why no restore reproduces its
        recorded image (its PSNR is recorded and named, not held to the floor)."""
        self.frames += 1
        if check.state_error > self.state_error or self.state_error_frame < 0:
            self.state_error, self.state_error_frame = check.state_error, frame
        self.tcp_error = max(self.tcp_error, check.tcp_error)
        if check.static_psnr is not None:
            self.checked_static = True
            self.static_psnr.append(check.static_psnr)
            self.static_sha256.append(check.static_sha256 or "")
            self.static_exact_frames += bool(check.static_exact)
            if unreproducible:
                self.unreproducible.append(
                    {"frame": frame, "psnr": _json_db(check.static_psnr), "why": unreproducible}
                )
            elif self.static_psnr_min is None or check.static_psnr < self.static_psnr_min:
                self.static_psnr_min, self.static_psnr_frame = check.static_psnr, frame

    def problem(self, tolerance: float = TOLERANCE, min_psnr: float = MIN_PSNR) -> str:
        """What fails the episode under --verify, in words ('' when nothing does)."""
        if self.state_error > tolerance:
            return (
                f"frame {self.state_error_frame}: the restored state differs from the recorded "
                f"one by {self.state_error:.3g} (more than {tolerance:g})"
            )
        if self.static_psnr_min is not None and self.static_psnr_min < min_psnr:
            return (
                f"frame {self.static_psnr_frame}: the re-rendered static image is "
                f"{self.static_psnr_min:.1f} dB from the recorded one (under {min_psnr:g} dB)"
            )
        return ""

    def as_json(self) -> dict:
        """Plain JSON for the episode's record."""
        return {
            "frames": self.frames,
            "state_error": self.state_error,
            "state_error_frame": self.state_error_frame,
            "tcp_error": self.tcp_error,
            "static_checked": self.checked_static,
            "static_psnr_min": (
                None if self.static_psnr_min is None else _json_db(self.static_psnr_min)
            ),
            "static_exact_frames": self.static_exact_frames,
            "static_psnr": [_json_db(v) for v in self.static_psnr],
            "static_sha256": self.static_sha256,
            "min_psnr": MIN_PSNR,
            "unreproducible": self.unreproducible,
        }


def _json_db(value: float) -> float | str:
    """A PSNR as JSON: ``"inf"`` for equal images."""
    return "inf" if math.isinf(value) else value


class FrameRenderer:
    """Renders frames of one scene from fixed cameras (matrices computed once)."""

    def __init__(self, scene: CalvinScene, cameras: tuple[BulletCamera, ...]) -> None:
        self.scene = scene
        self.cameras = cameras
        self._matrices = {c.name: (c.view_matrix(), c.projection_matrix()) for c in cameras}

    def render(self, camera: BulletCamera) -> np.ndarray:
        """One camera's image of the current state."""
        view, projection = self._matrices.get(camera.name, (None, None))
        return self.scene.render(camera, view, projection)

    def scene_error(self, got: np.ndarray, want: np.ndarray) -> float:
        """Largest difference of two ``scene_obs``: joints and lights as numbers, block
        positions in metres, block orientations as the angle between them (radians), so
        that Euler angles wrapping at +-pi or near gimbal lock do not count."""
        p = self.scene.p
        n = len(got) - 6 * len(self.scene.blocks)
        err = float(np.max(np.abs(got[:n] - want[:n]), initial=0.0))
        for a, b in zip(got[n:].reshape(-1, 6), want[n:].reshape(-1, 6), strict=True):
            err = max(err, float(np.max(np.abs(a[:3] - b[:3]))))
            qa = np.array(p.getQuaternionFromEuler(a[3:]))
            qb = np.array(p.getQuaternionFromEuler(b[3:]))
            if qa @ qb < 0:
                qb = -qb
            err = max(err, 4.0 * math.atan2(np.linalg.norm(qa - qb), np.linalg.norm(qa + qb)))
        return err

    def frame(
        self, frame: CalvinFrame, static: BulletCamera | None = None
    ) -> tuple[dict[str, np.ndarray], FrameCheck]:
        """Restore ``frame``, render every camera; the images and the frame's check.

        ``static``: also re-render CALVIN's static camera and compare it with the record.
        """
        self.scene.restore(frame.robot_obs, frame.scene_obs)
        images = {c.name: self.render(c) for c in self.cameras}
        robot, scene = self.scene.observe(float(frame.robot_obs[-1]))
        rec = frame.robot_obs
        state = max(
            float(np.max(np.abs(robot[ARM_JOINTS] - rec[ARM_JOINTS]))),
            abs(float(robot[GRIPPER_WIDTH] - rec[GRIPPER_WIDTH])),
            self.scene_error(scene, frame.scene_obs),
        )
        check = FrameCheck(state, float(np.max(np.abs(robot[TCP] - rec[TCP]))))
        if static is not None:
            img = self.render(static)
            check.static_psnr = psnr(img, frame.rgb_static)
            check.static_exact = bool(np.array_equal(img, frame.rgb_static))
            check.static_sha256 = image_sha256(img)
        return images, check
