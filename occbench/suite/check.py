"""``occbench check``: parse a task file, build its scene, step it, summarise it.

Every failure becomes one line ``FILE[:LINE:COL]: message``; nothing raises past
``check()`` for bad input.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occbench import catalog, protocol
from occbench.bddl import BDDLError, BDDLErrors, Problem, parse_file
from occbench.build import build_error_line
from occbench.suite.errors import GymnasiumCheckError

CHECK_STEPS = 5


@dataclass(frozen=True)
class CheckConfig:
    """``occbench check``: which task files to check, how far, how to report.

    Attributes:
        targets: task files (``.bddl``) or task ids.
        parse_only: only parse, do not build.
        json: print the reports as JSON.
    """

    targets: tuple[str, ...] = field(
        metadata={"positional": True, "nargs": "+", "metavar": "FILE_OR_TASK_ID"}
    )
    parse_only: bool = False
    json: bool = False


@dataclass
class CheckReport:
    """What ``check`` found for one target: errors (one line each) or a summary."""

    target: str
    errors: list[str] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when nothing went wrong."""
        return not self.errors


def summarize(problem: Problem) -> dict[str, Any]:
    """The parsed task in a few lists: objects, regions, goal."""
    return {
        "file": problem.path,
        "sha256": problem.sha256,
        "language": problem.language,
        "fixtures": {d.name: d.category for d in problem.fixtures},
        "objects": {d.name: d.category for d in problem.objects},
        "regions": [r.key for r in problem.regions],
        "obj_of_interest": list(problem.obj_of_interest),
        "goal": [str(p) for p in problem.goal],
    }


def check(target: str, *, parse_only: bool = False, steps: int = CHECK_STEPS) -> CheckReport:
    """Parse ``target`` (a task id or a file) and, unless ``parse_only``, build and step it."""
    report = CheckReport(target)
    try:
        path = catalog.resolve(target)
        problem = parse_file(path)
    except catalog.TaskNotFoundError as exc:
        report.errors.append(str(exc))
        return report
    except BDDLErrors as exc:
        report.errors.extend(str(e) for e in exc.errors)
        return report
    except BDDLError as exc:
        report.errors.append(str(exc))
        return report
    report.summary = summarize(problem)
    if parse_only:
        return report
    where = str(path)
    try:
        from occbench.env import OccEnv

        t0 = time.perf_counter()
        # the provider follows the id (occlusion/<stem>: libero), not the shared file
        provider = catalog.provider_of(target)
        env = OccEnv(problem, cameras=("agentview", "wrist"), provider=provider)
        built = time.perf_counter() - t0
        try:
            gymnasium_check(env)
            env.reset(seed=0)
            for _ in range(steps):
                obs, _, _, _, info = env.step(protocol.WARMUP_ACTION)
            report.summary.update(
                model_hash=env.model_hash,
                provider=env.scene.world.provider,
                cameras=[s.name for s in env.scene.camera_specs] + ["wrist"],
                evaluate=info,
                build_s=round(built, 3),
                image_shape=list(obs["agentview"].shape),
            )
        finally:
            env.close()
    except Exception as exc:  # whatever the file does, the other files' reports are kept
        report.errors.append(build_error_line(where, problem, exc))
    return report


def gymnasium_check(env: Any) -> None:
    """Gymnasium's own ``check_env`` (spaces, reset/step API, seeding), its warnings quiet."""
    import warnings

    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            check_env(env, skip_render_check=True)
        except AssertionError as exc:
            raise GymnasiumCheckError(f"gymnasium check_env: {exc}") from None


def format_report(report: CheckReport) -> str:
    """Human-readable summary of a passing check (errors are printed one per line instead)."""
    s = report.summary
    lines = [f"{s.get('file') or report.target}: ok"]
    lines.append(f"  language : {s['language']}")
    lines.append("  fixtures : " + ", ".join(f"{k} ({v})" for k, v in s["fixtures"].items()))
    lines.append("  objects  : " + ", ".join(f"{k} ({v})" for k, v in s["objects"].items()))
    lines.append("  regions  : " + ", ".join(s["regions"]))
    lines.append("  goal     : " + " ".join(s["goal"]))
    if "cameras" in s:
        lines.append("  cameras  : " + ", ".join(s["cameras"]))
        lines.append(f"  model    : {s['model_hash'][:16]} (built in {s['build_s']} s)")
        state = ", ".join(f"{k}={v}" for k, v in s["evaluate"].items())
        lines.append(f"  after {CHECK_STEPS} steps: {state}")
    return "\n".join(lines)


def check_paths(targets: list[str | Path], **kwargs: Any) -> list[CheckReport]:
    """``check`` for several targets."""
    return [check(str(t), **kwargs) for t in targets]


def robot_contacts(env: Any) -> set[str]:
    """Instances (the table excepted) that the robot touches right now."""
    from occbench.scene.scene import ROBOT_PREFIXES

    m, d, index = env.model, env.data, env.scene.index
    robot = np.array([m.body(b).name.startswith(ROBOT_PREFIXES) for b in range(m.nbody)])
    names = {i.ordinal: i.name for i in index.instances.values() if i.name != index.workspace}
    n = d.ncon
    g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
    touched = set()
    for g, other in ((g1, g2), (g2, g1)):
        owners = index.geom_owner[other[robot[m.geom_bodyid[g]]]]
        touched |= {names[o] for o in owners if o in names}
    return touched


def check_task(task: str | Path, steps: int = 10) -> None:
    """Assert that a task builds into a well-formed env (the public checker tests run per task).

    Checks: observations match the declared spaces, images are not blank, the goal
    does not hold at reset, the model hash is stable across builds, state get/set
    round-trips exactly, and stepping from a restored state repeats itself bit for bit.
    """
    from occbench.env import OccEnv

    env = OccEnv(task, cameras=("agentview", "wrist"), sim_state=True)
    try:
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs), "reset observation outside observation_space"
        assert info["success"] is False, f"{task}: goal already holds at reset: {info}"
        for cam in ("agentview", "wrist"):
            assert obs[cam].std() > 5.0, f"{task}: {cam} image is blank"
        for _ in range(steps):
            obs, reward, terminated, truncated, info = env.step(protocol.WARMUP_ACTION)
        assert env.observation_space.contains(obs), "step observation outside observation_space"
        touched = robot_contacts(env)
        assert not touched, f"{task}: the robot touches {sorted(touched)} at rest after reset"
        assert not terminated and reward == 0.0, f"{task}: goal holds after {steps} idle steps"
        state = env.get_state()
        env.set_state(state)
        assert np.array_equal(env.get_state(), state), "get_state/set_state does not round-trip"
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, size=(5, 7))
        first = [env.step(a)[0]["sim_state"] for a in actions]
        env.set_state(state)
        again = [env.step(a)[0]["sim_state"] for a in actions]
        assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True)), (
            f"{task}: stepping from a restored state is not deterministic"
        )
        model_hash = env.model_hash
    finally:
        env.close()
    other = OccEnv(task, cameras=())
    try:
        assert other.model_hash == model_hash, f"{task}: model hash differs between builds"
    finally:
        other.close()
