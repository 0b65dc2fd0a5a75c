"""One episode: device -> env.step -> frames buffered in memory, until kept, dropped or restarted.

An episode starts from a fixed init state (by index) or a freshly sampled one (by
seed), runs LIBERO's 10 warm-up steps (not recorded), then asks the device once
per control step. It is kept when the task's success has held for ``hold_steps``
consecutive steps, or when the operator keeps it; the operator may also discard it,
restart it, or quit. Nothing here touches the dataset: a dropped or crashed episode
never reaches it.

A frame is what the policy saw and what it did: the observation before the step
(images, state, flattened MuJoCo state, the success flag there) and the action
taken from it. The state after the last action is kept as ``final_state``.

Images and success are taken after re-deriving the simulation's quantities from
the state just reached (``env.set_state(state)``, which changes no physics): after
a physics step MuJoCo's positions lag the integrated state by one substep, and a
replay that restores the stored state must see exactly what was recorded.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from occbench import protocol
from occbench.collectors.base import DISCARD, KEEP, QUIT, RESET, Device, DeviceInput
from occbench.env import OccEnv
from occbench.protocol import EpisodeContext

HZ = float(protocol.CONTROL_HZ)
HOLD_STEPS = 10
KEPT, DISCARDED, RESTARTED, QUITTED, TIMED_OUT = "kept", "discarded", "restarted", "quit", "timeout"


@dataclass(frozen=True)
class EpisodeStart:
    """Where an episode starts: a fixed init state (``init_index``) or a fresh sample (``seed``)."""

    init_index: int | None = None
    seed: int | None = None


@dataclass(frozen=True)
class RecorderConfig:
    """How episodes are run.

    Attributes:
        hold_steps: consecutive successful steps after which an episode is kept.
        hz: control rate.
        realtime: wait for each control period (False: as fast as the machine goes).
        max_steps: steps after which the episode ends as ``timeout`` (None: never).
        keep_timeouts: keep an episode that reached ``max_steps`` (it is marked unsuccessful).
        cameras: the cameras recorded (build the env with ``cameras=()``: the recorder
            renders them itself).
    """

    hold_steps: int = HOLD_STEPS
    hz: float = HZ
    realtime: bool = True
    max_steps: int | None = None
    keep_timeouts: bool = False
    cameras: tuple[str, ...] = ("agentview", "wrist")


@dataclass(frozen=True)
class RecordedEpisode:
    """An episode in memory, ``T`` frames.

    Attributes:
        start: where it started.
        outcome: ``kept``, ``discarded``, ``restarted``, ``quit`` or ``timeout``.
        images: camera name -> (T, H, W, 3) uint8, as rendered during the episode.
        state: (T, 8) proprioceptive state.
        sim_state: (T, S) flattened MuJoCo state of each frame.
        action: (T, 7) the actions executed (float32 values, so storing them is exact).
        frame_success: (T,) the task's success at each frame's state.
        final_state: the state after the last action.
        success: the task's success at ``final_state`` (``evaluate()["success"]``).
        subgoals: the sub-goals at ``final_state``.
        step_ms: (T,) time each control step took (device, physics, rendering, view, log).
        late_steps: paced steps that overran their control period.
    """

    start: EpisodeStart
    outcome: str
    images: dict[str, np.ndarray]
    state: np.ndarray
    sim_state: np.ndarray
    action: np.ndarray
    frame_success: np.ndarray
    final_state: np.ndarray
    success: bool
    subgoals: dict[str, bool]
    step_ms: np.ndarray = field(repr=False)
    late_steps: int = 0

    def __len__(self) -> int:
        return len(self.action)

    @property
    def kept(self) -> bool:
        """Whether the episode goes into the dataset."""
        return self.outcome == KEPT


class StepSink(Protocol):
    """Something that sees every control step (the live view, the raw log)."""

    def on_step(self, step: StepInfo) -> None:
        """One control step happened."""
        ...


@dataclass(frozen=True)
class StepInfo:
    """One control step, as the live view and the raw log see it."""

    step: int
    device: DeviceInput
    action: np.ndarray
    observation: dict[str, np.ndarray]
    subgoals: dict[str, bool]
    streak: int
    hold_steps: int


class Pacer:
    """Holds a loop to a fixed rate with a monotonic clock; a late step does not rush the next."""

    def __init__(
        self,
        hz: float,
        realtime: bool,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.period = 1.0 / hz
        self.realtime = realtime
        self._clock, self._sleep = clock, sleep
        self._next = clock()
        self.late = 0

    def wait(self) -> None:
        """Sleep until the next period starts."""
        if not self.realtime:
            return
        self._next += self.period
        delay = self._next - self._clock()
        if delay > 0:
            self._sleep(delay)
        else:
            self.late += 1
            self._next = self._clock()


def observe(
    env: OccEnv, obs: dict[str, np.ndarray], cameras: tuple[str, ...]
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The cameras and ``evaluate()`` at the state just reached, derived as replay derives them."""
    if "sim_state" not in obs:
        raise ValueError("the recorder needs an env made with sim_state=True")
    env.set_state(obs["sim_state"])
    return {**obs, **env.render_cameras(cameras)}, env.evaluate()


def start_episode(
    env: OccEnv, start: EpisodeStart, cameras: tuple[str, ...]
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The protocol's start (init state, warm-up), observed as replay observes it."""
    obs, _ = protocol.start_episode(env, seed=start.seed, init_index=start.init_index)
    return observe(env, obs, cameras)


def record_episode(
    env: OccEnv,
    device: Device,
    task_id: str,
    start: EpisodeStart,
    config: RecorderConfig = RecorderConfig(),
    sinks: tuple[StepSink, ...] = (),
) -> RecordedEpisode:
    """Run one episode with the device in control; nothing is written anywhere."""
    cams = config.cameras
    obs, info = start_episode(env, start, cams)
    device.reset(
        EpisodeContext(task_id, env.problem, env.scene_view(), start.seed, start.init_index)
    )
    frames: dict[str, list[np.ndarray]] = {k: [] for k in (*cams, "state", "sim_state", "action")}
    success_flags: list[bool] = []
    step_ms: list[float] = []
    streak, outcome = 0, ""
    pacer = Pacer(config.hz, config.realtime)
    while not outcome:
        t0 = time.perf_counter()
        inp = device.read()
        if QUIT in inp.events:
            outcome = QUITTED
        elif DISCARD in inp.events:
            outcome = DISCARDED
        elif RESET in inp.events:
            outcome = RESTARTED
        elif KEEP in inp.events and success_flags:
            outcome = KEPT
        if outcome:
            break
        # float32 is what the dataset stores: execute exactly the stored action
        action = np.clip(inp.action, -1.0, 1.0).astype(np.float32).astype(np.float64)
        for cam in cams:
            frames[cam].append(obs[cam])
        frames["state"].append(obs["state"])
        frames["sim_state"].append(obs["sim_state"])
        frames["action"].append(action)
        success_flags.append(bool(info["success"]))
        obs, info = observe(env, env.step(action)[0], cams)
        streak = streak + 1 if info["success"] else 0
        step = StepInfo(
            len(success_flags), inp, action, obs, protocol.subgoals(info), streak, config.hold_steps
        )
        for sink in sinks:
            sink.on_step(step)
        step_ms.append((time.perf_counter() - t0) * 1000.0)
        if streak >= config.hold_steps:
            outcome = KEPT
        elif config.max_steps is not None and len(success_flags) >= config.max_steps:
            outcome = KEPT if config.keep_timeouts else TIMED_OUT
        else:
            pacer.wait()
    n, state_size = len(success_flags), len(obs["sim_state"])
    images = {
        c: np.stack(frames[c]) if n else np.zeros((0, env.image_size, env.image_size, 3), np.uint8)
        for c in cams
    }
    return RecordedEpisode(
        start=start,
        outcome=outcome,
        images=images,
        state=np.asarray(frames["state"], dtype=np.float64).reshape(n, 8),
        sim_state=np.asarray(frames["sim_state"], dtype=np.float64).reshape(n, state_size),
        action=np.asarray(frames["action"], dtype=np.float64).reshape(n, 7),
        frame_success=np.asarray(success_flags, dtype=bool),
        final_state=env.get_state(),
        success=bool(info["success"]),
        subgoals=protocol.subgoals(info),
        step_ms=np.asarray(step_ms),
        late_steps=pacer.late,
    )
