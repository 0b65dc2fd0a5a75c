"""The body of a CALVIN replay worker: one PyBullet scene, episodes in turn, one fragment each.

A worker (the command itself with one worker, a spawned process, or a Ray actor)
reads the split read-only, builds CALVIN's scene from the checkout once and, for each
episode it is given, streams its frames: read, restore, render the ring, check, and
add to the episode's own LeRobot dataset (a fragment), whose record is written last
as its mark of being whole. Everything it returns is plain JSON.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occbench.calvin.cameras import BulletCamera
from occbench.calvin.errors import CalvinError
from occbench.calvin.render import EpisodeChecks, FrameRenderer
from occbench.calvin.scene import CalvinScene, load_setup
from occbench.calvin.source import CalvinSplit
from occbench.dataset import sidecar
from occbench.dataset.format import ROBOT_TYPE, image_key, rgb_encoder
from occbench.replay.errors import EpisodeError
from occbench.replay.fragment import PREVIEW_FILE, RECORD_FILE, fragment_dir

STATIC, GRIPPER = "static", "gripper"
ACTION_NAMES = ["x", "y", "z", "rx", "ry", "rz", "gripper"]
REL_ACTION_NAMES = ["dx", "dy", "dz", "drx", "dry", "drz", "gripper"]


@dataclass(frozen=True)
class CalvinJob:
    """What every worker of one CALVIN replay does.

    Attributes:
        split: the CALVIN split folder.
        checkout: the ``calvin_env`` checkout.
        scene: ``A`` .. ``D``, or ``auto`` (each episode's from ``scene_info.npy``).
        parts: the folder fragments are written to.
        cameras: the ring cameras to render.
        renderer: ``egl`` or ``tiny`` (resolved: every worker renders the same way).
        features: the output dataset's features.
        fps: frames per second of the output.
        verify: a restored state or static frame off the record fails the episode.
        encoder_threads: threads per video encoder (None: the codec's default).
        unreproducible: ``{frame: why}``: recorded frames no restore reproduces (their PSNR
            is recorded and named, not held to the floor).
    """

    split: str
    checkout: str
    scene: str
    parts: str
    cameras: tuple[BulletCamera, ...]
    renderer: str
    features: dict[str, dict[str, Any]]
    fps: int
    verify: bool
    encoder_threads: int | None = None
    unreproducible: dict[int, str] = field(default_factory=dict)


def output_features(
    split: CalvinSplit, robot_labels: list[str], scene_labels: list[str], cameras: tuple
) -> dict[str, dict[str, Any]]:
    """The output dataset's features: recorded views, ring views, states, actions, indices."""

    def video(h: int, w: int) -> dict[str, Any]:
        return {"dtype": "video", "shape": (h, w, 3), "names": ["height", "width", "channels"]}

    out: dict[str, dict[str, Any]] = {image_key(STATIC): video(*split.static_size)}
    if split.gripper_size is not None:
        out[image_key(GRIPPER)] = video(*split.gripper_size)
    for cam in cameras:
        out[image_key(cam.name)] = video(cam.height, cam.width)
    out.update(
        {
            "observation.state": {"dtype": "float32", "shape": (15,), "names": robot_labels},
            "observation.environment_state": {
                "dtype": "float32",
                "shape": (len(scene_labels),),
                "names": scene_labels,
            },
            "action": {"dtype": "float32", "shape": (7,), "names": ACTION_NAMES},
            "action.relative": {"dtype": "float32", "shape": (7,), "names": REL_ACTION_NAMES},
            "calvin.robot_obs": {"dtype": "float64", "shape": (15,), "names": robot_labels},
            "calvin.scene_obs": {
                "dtype": "float64",
                "shape": (len(scene_labels),),
                "names": scene_labels,
            },
            "calvin.frame_index": {"dtype": "int64", "shape": (1,), "names": None},
            "calvin.annotation_index": {"dtype": "int64", "shape": (1,), "names": None},
        }
    )
    return out


class CalvinWorker:
    """Replays episodes of one job; a scene is built when an episode needs it and kept
    until an episode of another scene comes (a mixed split's scenes are contiguous)."""

    def __init__(self, job: CalvinJob) -> None:
        from occbench._logging import quiet_datasets, quiet_libav

        quiet_libav()
        quiet_datasets()
        self.job = job
        self.split = CalvinSplit(job.split)
        self.setups: dict[str, Any] = {}
        self.scene: str | None = None
        self.renderer: FrameRenderer | None = None
        self.render_s = 0.0

    def scene_of(self, row: int) -> str:
        """Episode ``row``'s scene: the job's, or the split's ``scene_info.npy`` one."""
        return self.split.scene_of(row) if self.job.scene == "auto" else self.job.scene

    def open_scene(self, scene: str) -> FrameRenderer:
        """Scene ``scene`` and its renderer (made once, remade when the scene changes)."""
        if self.renderer is not None and self.scene != scene:
            self.close()
        if self.renderer is None:
            if scene not in self.setups:
                self.setups[scene] = load_setup(self.job.checkout, scene)
            sizes = [c.width for c in self.job.cameras] + [c.height for c in self.job.cameras]
            sizes.extend(self.split.static_size)
            made = CalvinScene(self.setups[scene], self.job.renderer, max(sizes))
            if made.renderer != self.job.renderer:
                made.close()
                got, want = made.renderer, self.job.renderer
                raise CalvinError(f"this worker renders with {got}, the replay with {want}")
            self.renderer, self.scene = FrameRenderer(made, self.job.cameras), scene
        return self.renderer

    def run(self, row: int) -> dict[str, Any]:
        """Replay one episode; its result (``status`` ok or failed, with the reason)."""
        started = time.perf_counter()
        result: dict[str, Any] = {"episode": row, "status": "failed", "frames": 0}
        folder = fragment_dir(Path(self.job.parts), row)
        try:
            record = self._write(row, folder)
            result.update(status="ok", frames=record["length"], render_s=self.render_s)
            if record["checks"]["unreproducible"]:
                result["unreproducible"] = record["checks"]["unreproducible"]
        except (EpisodeError, CalvinError) as exc:
            result["reason"] = exc.reason if isinstance(exc, EpisodeError) else str(exc)
        except Exception as exc:  # noqa: BLE001  (one episode's failure must not stop the rest)
            result["reason"] = f"{type(exc).__name__}: {exc}"
        if result["status"] != "ok":
            shutil.rmtree(folder, ignore_errors=True)
        result["seconds"] = time.perf_counter() - started
        return result

    def _write(self, row: int, folder: Path) -> dict[str, Any]:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        episode = self.split.episode(row)
        scene = self.scene_of(row)
        renderer = self.open_scene(scene)
        static = self.setups[scene].static_camera if self.job.verify else None
        n = len(episode)
        keep = {0: "first", n // 2: "middle", n - 1: "last"}
        preview: list[tuple[str, list[tuple[str, np.ndarray]]]] = []
        checks = EpisodeChecks()
        digests: dict[str, list[str]] = {c.name: [] for c in self.job.cameras}
        render_s = 0.0
        shutil.rmtree(folder, ignore_errors=True)
        ds = LeRobotDataset.create(
            f"occbench/{folder.name}",
            fps=self.job.fps,
            features=self.job.features,
            root=folder,
            robot_type=ROBOT_TYPE,
            use_videos=True,
            rgb_encoder=rgb_encoder(),
            streaming_encoding=True,
            encoder_threads=self.job.encoder_threads,
        )
        saved = False
        try:
            for t, frame in enumerate(self.split.frames(episode)):
                tick = time.perf_counter()
                images, check = renderer.frame(frame, static)
                render_s += time.perf_counter() - tick
                checks.add(frame.index, check, self.job.unreproducible.get(frame.index))
                if self.job.verify and (problem := checks.problem()):
                    raise EpisodeError(row, problem)
                out: dict[str, Any] = {image_key(STATIC): frame.rgb_static}
                if frame.rgb_gripper is not None:
                    out[image_key(GRIPPER)] = frame.rgb_gripper
                for name, image in images.items():
                    out[image_key(name)] = image
                    digests[name].append(sidecar.image_sha256(image))
                out.update(
                    {
                        "observation.state": frame.robot_obs.astype(np.float32),
                        "observation.environment_state": frame.scene_obs.astype(np.float32),
                        "action": frame.actions.astype(np.float32),
                        "action.relative": frame.rel_actions.astype(np.float32),
                        "calvin.robot_obs": frame.robot_obs,
                        "calvin.scene_obs": frame.scene_obs,
                        "calvin.frame_index": np.array([frame.index], dtype=np.int64),
                        "calvin.annotation_index": np.array(
                            [episode.annotations[t]], dtype=np.int64
                        ),
                        "task": episode.tasks[t],
                    }
                )
                ds.add_frame(out)
                if t in keep:
                    tiles = [(STATIC, frame.rgb_static), *images.items()]
                    preview.append((f"{keep[t]} frame ({frame.index})", tiles))
            ds.save_episode()
            saved = True
        finally:
            try:
                ds.finalize()
            except Exception:  # noqa: BLE001  (an episode that failed leaves a half writer)
                if saved:
                    raise
        from occbench.viz import contact_sheet

        contact_sheet(preview, folder / PREVIEW_FILE)
        record = {
            "source_episode_index": row,
            "calvin_start": episode.start,
            "calvin_end": episode.end,
            "length": n,
            "scene": scene,
            "renderer": self.job.renderer,
            "tasks": sorted(set(episode.tasks) - {""}),
            "frame_sha256": digests,
            "checks": {**checks.as_json(), "verified": self.job.verify},
        }
        self.render_s = render_s
        sidecar.write_atomic(folder / RECORD_FILE, json.dumps(record) + "\n")
        return record

    def close(self) -> None:
        """Disconnect the scene."""
        if self.renderer is not None:
            self.renderer.scene.close()
            self.renderer, self.scene = None, None
