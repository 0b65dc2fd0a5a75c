"""One scored episode under the protocol, run defensively: it always ends with a record.

The episode starts as ``occbench.protocol.start_episode`` says (init state, then the
warm-up), then asks the policy until the goal holds or ``max_steps`` policy steps
have passed; chunks run open loop. A policy that raises, returns NaN or the wrong
shape, or takes longer than the step timeout costs only its episode, which is
recorded with the reason. Actions outside [-1, 1] are clipped and counted; an
unstable simulation is recorded as such.
"""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import mujoco
import numpy as np

from occbench import protocol, tether
from occbench.env import OccEnv, real_numbers
from occbench.eval.isolation import PolicyFailed
from occbench.eval.video import VideoFrame, capture
from occbench.protocol import EpisodeContext, PolicyUnavailable


@dataclass(frozen=True)
class EpisodeSpec:
    """Episode ``episode`` of ``task``: it starts from init state ``init_index``."""

    task: str
    episode: int
    init_index: int
    seed: int
    max_steps: int


@dataclass
class EpisodeRecord:
    """One line of ``episodes.jsonl``."""

    task: str
    episode: int
    init_index: int
    seed: int
    success: bool
    steps: int
    wall_s: float
    subgoals: dict[str, bool]
    error: str | None = None
    clipped_actions: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    """Keys the policy adds (its ``episode_extra()``), written at the top level of the line."""

    def as_json(self) -> dict[str, Any]:
        """The record as a JSON object; the policy's own keys (``extra``) sit at the top level."""
        d = asdict(self)
        extra = d.pop("extra")
        return {**d, **{k: v for k, v in extra.items() if k not in d}}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> EpisodeRecord:
        """Back from ``as_json`` (keys that are not fields return to ``extra``)."""
        names = {f.name for f in fields(cls)} - {"extra"}
        extra = dict(data.get("extra", {}))
        extra.update({k: v for k, v in data.items() if k not in names and k != "extra"})
        return cls(**{k: v for k, v in data.items() if k in names}, extra=extra)


def lost_record(spec: EpisodeSpec, why: str) -> EpisodeRecord:
    """The record of an episode whose worker was lost before it could report."""
    return EpisodeRecord(
        spec.task, spec.episode, spec.init_index, spec.seed, False, 0, 0.0, {}, why
    )


class StepTimeout(Exception):
    """The policy took longer than the step timeout."""


def _alarm(_signum: int, _frame: object) -> None:
    raise StepTimeout


def call_with_timeout(fn: Callable[[], Any], seconds: float) -> Any:
    """Run ``fn`` and raise StepTimeout if it takes longer than ``seconds`` (main thread only)."""
    if seconds <= 0:
        return fn()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        return fn()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def plain_extra(extra: Any) -> dict[str, Any]:
    """A policy's ``episode_extra()`` as JSON data (numpy scalars and arrays as numbers and
    lists), or TypeError naming what is not, so its episode is lost with that reason."""

    def plain(value: Any) -> Any:
        if isinstance(value, (np.generic, np.ndarray)):
            return value.tolist()
        raise TypeError(f"episode_extra() returned a {type(value).__name__}, not JSON data")

    if not isinstance(extra, dict):
        raise TypeError(f"episode_extra() returned a {type(extra).__name__}, not a dict")
    return json.loads(json.dumps({str(k): v for k, v in extra.items()}, default=plain))


def check_action(out: Any) -> list[np.ndarray]:
    """The policy's output as a list of (7,) actions, or ValueError saying what is wrong."""
    a = real_numbers(out, "the policy's action")
    if a.shape == (7,):
        chunk = [a]
    elif a.ndim == 2 and a.shape[1] == 7 and len(a) > 0:
        chunk = list(a)
    else:
        raise ValueError(f"policy returned shape {a.shape}, expected (7,) or (T, 7)")
    if not np.all(np.isfinite(a)):
        raise ValueError("policy returned NaN or infinite values")
    return chunk


def unstable(data: mujoco.MjData) -> str | None:
    """Why the simulation went unstable, or None."""
    for warning in ("BADQPOS", "BADQVEL", "BADQACC"):
        if data.warning[getattr(mujoco.mjtWarning, f"mjWARN_{warning}")].number > 0:
            return (
                f"simulation unstable: MuJoCo reset it after {warning} (non-finite or huge values)"
            )
    if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
        return "simulation unstable: non-finite positions or velocities"
    return None


def run_episode(
    env: OccEnv,
    policy: Any,
    spec: EpisodeSpec,
    *,
    step_timeout: float = protocol.STEP_TIMEOUT_S,
    on_step: Callable[[], None] | None = None,
    frames: list[VideoFrame] | None = None,
) -> EpisodeRecord:
    """Run one episode under LIBERO's protocol and return its record, errors included."""
    t0 = time.perf_counter()
    steps = clipped = 0
    info: dict[str, Any] = {}
    error = None
    extra: dict[str, Any] = {}
    try:
        obs, info = protocol.start_episode(env, seed=spec.seed, init_index=spec.init_index)
        view = env.scene_view() if policy.needs.privileged else None
        ctx = EpisodeContext(
            spec.task, env.problem, view, seed=spec.seed, init_index=spec.init_index
        )
        call_with_timeout(lambda: policy.reset(ctx), step_timeout)
        success = bool(info["success"])
        pending: list[np.ndarray] = []
        while not success and steps < spec.max_steps:
            if not pending:
                pending = check_action(call_with_timeout(lambda o=obs: policy.act(o), step_timeout))
            action = pending.pop(0)
            if np.any(np.abs(action) > 1.0):
                clipped += 1
                action = np.clip(action, -1.0, 1.0)
            obs, _, terminated, _, info = env.step(action)
            steps += 1
            success = bool(terminated)
            if frames is not None:
                frames.append(capture(env, obs, info, steps))
            if on_step is not None:
                on_step()
            why = unstable(env.data)
            if why:
                raise RuntimeError(why)
        get_extra = getattr(policy, "episode_extra", None)
        extra = plain_extra(get_extra()) if callable(get_extra) else {}
    except PolicyUnavailable:  # the run stops; this episode stays unplayed
        raise
    except StepTimeout:
        error = f"policy step took longer than the step timeout ({step_timeout:g} s)"
    except PolicyFailed as exc:  # in its own process: the reason as it gave it
        error = str(exc)
    except Exception as exc:  # the episode is lost, the run goes on
        error = f"{type(exc).__name__}: {exc}"
    except (KeyboardInterrupt, SystemExit) as exc:
        if not tether.leaves_ctrl_c_to_its_parent():
            raise  # the operator's Ctrl-C (or the code's exit) stops the run
        error = f"{type(exc).__name__}: {exc}"  # raised by the policy: a worker ignores Ctrl-C
    subgoals = protocol.subgoals(info)
    return EpisodeRecord(
        spec.task,
        spec.episode,
        spec.init_index,
        spec.seed,
        bool(info.get("success", False)) and error is None,
        steps,
        round(time.perf_counter() - t0, 3),
        subgoals,
        error,
        clipped,
        extra,
    )


def rollout(
    env: OccEnv,
    policy: Any,
    task_id: str,
    *,
    max_steps: int,
    init_state: int,
    seed: int | None = None,
) -> EpisodeRecord:
    """One episode from init state ``init_state`` with no step timeout (calibration, tests)."""
    spec = EpisodeSpec(
        task_id, init_state, init_state, init_state if seed is None else seed, max_steps
    )
    return run_episode(env, policy, spec, step_timeout=0)
