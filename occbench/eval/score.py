"""``occbench score``: run a policy on tasks through the runner, then score the records."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occbench import catalog, protocol, versions
from occbench.eval import runner, summary
from occbench.policies import registry


def manifest(settings: runner.RunSettings) -> dict[str, Any]:
    """What a number depends on: code and library versions, task hashes, protocol, policy."""
    return {
        **versions.manifest(),
        "task_sha256": {t: catalog.load(t).sha256 for t in settings.tasks},
        "model_hash": {t: _model_hash(t) for t in settings.tasks},
        "protocol": {
            "episodes_per_task": settings.episodes,
            "seed": settings.seed,
            "warmup_steps": protocol.WARMUP_STEPS,
            "max_steps": settings.max_steps,
            "init_state": protocol.INIT_STATE_RULE,
            "control_hz": protocol.CONTROL_HZ,
            "step_timeout_s": settings.step_timeout,
        },
        "policy": {"name": settings.policy, "options": settings.policy_args},
    }


def _model_hash(task: str) -> str:
    from occbench import init_states

    return init_states.load(init_states.path_for(catalog.resolve(task))).model_hash


@dataclass(frozen=True)
class ScoreConfig:
    """A scoring run: which policy, on which tasks, how many episodes, where to.

    Attributes:
        policy: a policy name (see ``occbench policies``) or ``package.module:Class``.
        policy_args: ``KEY=VALUE`` options of the policy's ``Config`` (repeatable).
        suite: the suite whose tasks are scored (when no tasks are given).
        tasks: comma-separated task ids (instead of the suite's).
        episodes: episodes per task; episode i starts from init state i (the protocol: 50).
        seed: seed of episode 0; episode i is seeded seed + i.
        workers: episodes run at once (one process each).
        backend: ``local`` (processes on this machine) or ``ray``.
        ray_address: an existing Ray cluster (default: ``RAY_ADDRESS`` or a local one).
        out: the run folder.
        video: an mp4 per episode (agent view | wrist).
        resume: finish the run in the run folder.
        step_timeout: seconds a policy step may take before its episode is lost.
        max_steps: override every task's max steps (default: each task's own).
    """

    policy: str
    policy_args: dict[str, str] = field(default_factory=dict, metadata={"flag": "--policy-arg"})
    suite: str | None = "occlusion"
    tasks: tuple[str, ...] = ()
    episodes: int = 50
    seed: int = 0
    workers: int = 1
    backend: str = field(default="local", metadata={"choices": ("local", "ray")})
    ray_address: str | None = None
    out: Path = Path("runs/score")
    video: bool = False
    resume: bool = False
    step_timeout: float = 60.0
    max_steps: int | None = None


def score(policy: str, *, progress: bool = True, **options: Any) -> dict[str, Any]:
    """Score ``policy`` (``options``: the fields of ``ScoreConfig``); see ``run_score``."""
    return run_score(ScoreConfig(policy, **options), progress=progress)


def run_score(config: ScoreConfig, *, progress: bool = True) -> dict[str, Any]:
    """Run ``config``; write episodes.jsonl, summary.json, table.md and success.png in its out."""
    policy_args = dict(config.policy_args)
    registry.build(config.policy, policy_args)  # fail here, once, on a bad policy or option
    task_ids = tuple(config.tasks or catalog.task_files(config.suite))
    for t in task_ids:
        catalog.resolve(t)
    settings = runner.RunSettings(
        policy=config.policy,
        policy_args=policy_args,
        tasks=task_ids,
        episodes=config.episodes,
        seed=config.seed,
        step_timeout=config.step_timeout,
        max_steps=runner.resolve_max_steps(task_ids, config.max_steps),
        video=config.video,
    )
    info = manifest(settings)
    records = runner.run(
        settings,
        config.out,
        workers=config.workers,
        backend=config.backend,
        resume=config.resume,
        manifest=info,
        progress=progress,
        ray_address=config.ray_address,
    )
    return summary.write_outputs(config.out, records, config.policy, task_ids, info)
