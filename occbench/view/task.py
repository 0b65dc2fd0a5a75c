"""``occbench view TASK``: a task in 3D, from any init state, stepped by its scripted expert.

The page has an init-state slider, *reset*, *step* and *play* (the expert at 20 Hz),
the sub-goals, the ring cameras as frusta with their images, and each camera's
visible fraction of the critical cue.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from occbench.protocol import CONTROL_HZ, start_episode, subgoals
from occbench.view.page import ScenePage, ViewError, scene_cameras


def goal_markdown(goals: dict[str, bool], step: int, success: bool) -> str:
    """The sub-goals as a markdown list, with the step and the task's success."""
    lines = [f"step **{step}**, success: **{'yes' if success else 'no'}**", ""]
    lines += [f"- {'✅' if ok else '⬜'} `{name}`" for name, ok in goals.items()]
    return "\n".join(lines)


class TaskViewer(ScenePage):
    """A task's page: pick the init state, step through the scripted expert.

    Args:
        task: a task id or ``.bddl`` path.
        ring: the ring preset or azimuths added to the scene (``occbench.scene.ring.ring``).
        cameras: cameras to draw (default: agent view, wrist and the ring).
        init_index: the init state shown first.
        **kwargs: passed to ``ScenePage`` (server, host, port, robot_look, image_size).
    """

    def __init__(
        self,
        task: str,
        *,
        ring: str | Sequence[float] = "libero",
        cameras: Sequence[str] | None = None,
        init_index: int = 0,
        **kwargs: Any,
    ) -> None:
        import occbench
        from occbench.scene.ring import ring as make_ring

        try:
            env = occbench.make(task, cameras=(), extra_cameras=make_ring(ring))
        except (FileNotFoundError, KeyError) as exc:
            raise ViewError(f"cannot open task {task!r}: {exc}") from None
        self.task_id = str(task)
        try:
            self.n_init = len(env.load_init_states())
        except Exception:  # noqa: BLE001  (a task file without stored init states: seeds)
            self.n_init = 0
        if self.n_init and not 0 <= init_index < self.n_init:
            env.close()
            raise ViewError(f"--init {init_index}: {task} has init states 0..{self.n_init - 1}")
        super().__init__(env, scene_cameras(env.model, cameras), **kwargs)
        self.policy: Any = None
        self.step_count = 0
        self.playing = False
        self._next_play = 0.0
        self.info: dict[str, Any] = {}
        gui = self.server.gui
        with gui.add_folder("Task", order=-1):
            gui.add_markdown(f"**{self.task_id}**: {env.problem.language}")
            top = max(self.n_init - 1, 1)
            self.init_slider = gui.add_slider(
                "Init state", 0, top, 1, min(init_index, top), disabled=self.n_init == 0
            )
            self.reset_button = gui.add_button("Reset")
            self.step_button = gui.add_button("Step expert")
            self.play_button = gui.add_button("Play / pause expert")
            self.goals_md = gui.add_markdown("")
        self.init_slider.on_update(lambda _e: self.post(self.reset))
        self.reset_button.on_click(lambda _e: self.post(self.reset))
        self.step_button.on_click(lambda _e: self.post(self.step))
        self.play_button.on_click(lambda _e: self.post(self.toggle_play))
        self.reset()

    def reset(self) -> None:
        """Restore the chosen init state, run the warm-up steps, start the expert's plan."""
        from occbench.policies.scripted import ScriptedPolicy
        from occbench.protocol import EpisodeContext

        index = int(self.init_slider.value) if self.n_init else None
        seed = None if index is not None else 0
        _, self.info = start_episode(self.env, seed=seed, init_index=index)
        self.step_count = 0
        self.playing = False
        self.policy = ScriptedPolicy()
        try:
            self.policy.reset(
                EpisodeContext(self.task_id, self.env.problem, self.env.scene_view(), seed, index)
            )
        except LookupError as exc:  # no plan for this task: the page still shows it
            self.policy = None
            self.goals_md.content = f"no scripted expert: {exc}"
        self._pending: list[np.ndarray] = []
        self.show_state()

    def step(self) -> None:
        """One control step of the expert."""
        if self.policy is None:
            return
        if not self._pending:
            out = np.asarray(self.policy.act({}), dtype=np.float64)
            self._pending = list(out) if out.ndim == 2 else [out]
        _, _, _, _, self.info = self.env.step(np.clip(self._pending.pop(0), -1.0, 1.0))
        self.step_count += 1
        self.show_state(cameras=not self.playing or self.step_count % 5 == 0)

    def toggle_play(self) -> None:
        """Start or stop playing the expert at 20 Hz."""
        self.playing = not self.playing
        self._next_play = time.monotonic()
        if not self.playing:
            self.refresh_cameras()

    def show_state(self, cameras: bool = True) -> None:
        """The scene, the frusta and the sub-goals at the current state."""
        super().show_state(cameras)
        if self.policy is not None or not self.goals_md.content:
            self.goals_md.content = goal_markdown(
                subgoals(self.info), self.step_count, bool(self.info.get("success"))
            )

    def tick(self) -> None:
        """Play the expert while *play* is on."""
        if self.playing and time.monotonic() >= self._next_play:
            self._next_play += 1.0 / CONTROL_HZ
            self.step()
