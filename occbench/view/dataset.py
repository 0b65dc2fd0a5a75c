"""``occbench view DATASET``: scrub a recorded episode frame by frame, from its stored states.

The scene is compiled from the model XML stored with the dataset, each frame's
float64 MuJoCo state is restored (no physics is stepped: what is drawn is exactly
what was recorded), and only the bodies that moved are sent to the page. The
recorded cameras' video frames are shown beside the 3D view; the frusta's images
and visible fractions are rendered when playback pauses.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np

from occbench.dataset.format import conventions_of, episode_video
from occbench.protocol import CONTROL_HZ, subgoals
from occbench.view.page import ScenePage, ViewError, as_uint8, scene_cameras
from occbench.view.task import goal_markdown

IMAGE_PREFIX = "observation.images."


def model_cameras(xml: str) -> set[str]:
    """Names of the cameras a stored model already has."""
    return {c.get("name", "") for c in ET.fromstring(xml).iter("camera")}


class DatasetViewer(ScenePage):
    """A dataset's page: an episode dropdown, a frame slider, play at 20 frames/s, the videos.

    Args:
        root: the dataset folder (``occbench collect`` or ``occbench replay`` output).
        ring: ring cameras added to the stored model for the frusta (those it lacks).
        episode: the episode shown first.
        **kwargs: passed to ``ScenePage``.
    """

    def __init__(
        self,
        root: str | Path,
        *,
        ring: str | tuple[float, ...] = "libero",
        episode: int = 0,
        **kwargs: Any,
    ) -> None:
        from occbench.env import OccEnv
        from occbench.replay.errors import ReplayError
        from occbench.replay.source import Source
        from occbench.scene.ring import ring as make_ring

        try:
            self.source = Source(root)
        except ReplayError as exc:
            raise ViewError(str(exc)) from None
        spec = self.source.spec
        xml = self.source.model_xml(spec.model_hash)
        have = model_cameras(xml)
        extra = tuple(c for c in make_ring(ring) if c.name not in have)
        env = OccEnv(
            spec.task_id,
            cameras=(),
            image_size=spec.image_size,
            extra_cameras=extra,
            model_xml=xml,
        )
        self.episodes = [i for i in self.source.episode_indices if i in self.source.records]
        if episode not in self.episodes:
            env.close()
            if not self.episodes:
                raise ViewError(f"{root} has no complete episode to show")
            raise ViewError(
                f"--episode {episode}: {root} has episodes {self.episodes[0]}..{self.episodes[-1]}"
            )
        self.video_keys = [
            k
            for k, f in self.source.features.items()
            if f["dtype"] == "video" and k.startswith(IMAGE_PREFIX)
        ]
        self.conventions = conventions_of(spec)  # LeRobot's LIBERO layout is stored rotated
        super().__init__(env, scene_cameras(env.model), image_size=spec.image_size, **kwargs)
        self.states = np.zeros((0, env.model.nq))
        self.videos: dict[str, np.ndarray] = {}
        self.frame = 0
        self.playing = False
        self._next_play = 0.0
        gui = self.server.gui
        with gui.add_folder("Episode", order=-1):
            gui.add_markdown(f"**{Path(root).name}**: {spec.task_id}, {spec.instruction}")
            self.episode_menu = gui.add_dropdown(
                "Episode",
                [str(i) for i in self.episodes],
                initial_value=str(episode if episode in self.episodes else self.episodes[0]),
            )
            self.frame_slider = gui.add_slider("Frame", 0, 1, 1, 0)
            self.play_button = gui.add_button("Play / pause")
            self.record_md = gui.add_markdown("")
            self.goals_md = gui.add_markdown("")
        with gui.add_folder("Recorded videos"):
            blank = np.zeros((8, 8, 3), np.uint8)
            self.video_images = {
                k: gui.add_image(blank, label=k[len(IMAGE_PREFIX) :], format="jpeg")
                for k in self.video_keys
            }
        self.episode_menu.on_update(lambda _e: self.post(self.load_episode))
        self.frame_slider.on_update(lambda _e: self.post(self._slider_moved))
        self.play_button.on_click(lambda _e: self.post(self.toggle_play))
        self.load_episode()

    def load_episode(self) -> None:
        """Read the chosen episode's states and decode its videos; show its first frame."""
        from occbench.replay.errors import EpisodeError

        index = int(self.episode_menu.value)
        try:
            episode = self.source.episode(index)
        except EpisodeError as exc:
            self.record_md.content = f"episode {index} cannot be shown: {exc}"
            return
        self.states = episode.states
        self.videos = {
            k: episode_video(self.source.dataset, index, k)
            for k in self.video_keys
        }
        r = episode.record
        self.record_md.content = (
            f"{len(self.states)} frames, init state {r.get('init_index')}, seed {r.get('seed')}, "
            f"success **{r.get('success')}**"
        )
        self.playing = False
        self.frame_slider.max = max(len(self.states) - 1, 1)
        self.frame_slider.value = 0
        self.show_frame(0, cameras=True)

    def _slider_moved(self) -> None:
        value = int(self.frame_slider.value)
        if value != self.frame:
            self.show_frame(value, cameras=not self.playing)

    def show_frame(self, frame: int, cameras: bool = False) -> None:
        """Restore frame ``frame``'s state and send what moved, with the videos' frames."""
        frame = int(np.clip(frame, 0, len(self.states) - 1))
        self.frame = frame
        self.env.set_state(self.states[frame])
        self.drawing.update(self.env.data)
        self.rig.update_poses(self.env.data)
        with self.server.atomic():
            for key, handle in self.video_images.items():
                frames = self.videos.get(key)
                if frames is not None and frame < len(frames):
                    handle.image = self.upright(key, frame)
        info = self.env.evaluate()
        self.goals_md.content = goal_markdown(subgoals(info), frame, bool(info["success"]))
        if cameras:
            self.refresh_cameras()

    def upright(self, key: str, frame: int) -> np.ndarray:
        """Recorded video ``key``'s frame ``frame`` as occbench draws it (upright)."""
        return as_uint8(self.conventions.restore(self.videos[key][frame]))

    def toggle_play(self) -> None:
        """Start or stop playback at 20 frames/s (from the start when at the end)."""
        self.playing = not self.playing
        if self.playing and self.frame >= len(self.states) - 1:
            self.show_frame(0)
        self._next_play = time.monotonic()
        if not self.playing:
            self.refresh_cameras()

    def tick(self) -> None:
        """Advance playback."""
        if not self.playing or time.monotonic() < self._next_play:
            return
        self._next_play += 1.0 / CONTROL_HZ
        if self.frame >= len(self.states) - 1:
            self.toggle_play()
            return
        self.show_frame(self.frame + 1)
        self.frame_slider.value = self.frame
