"""``occbench score``: run a policy on tasks through the runner, then score the records."""

from __future__ import annotations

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


def score(
    policy: str,
    *,
    policy_args: dict[str, str] | None = None,
    tasks: list[str] | None = None,
    suite: str | None = "occlusion",
    episodes: int = 50,
    seed: int = 0,
    workers: int = 1,
    backend: str = "local",
    out: str | Path = "runs/score",
    video: bool = False,
    resume: bool = False,
    step_timeout: float = 60.0,
    max_steps: int | None = None,
    progress: bool = True,
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Score ``policy``; write episodes.jsonl, summary.json, table.md and success.png in ``out``."""
    policy_args = dict(policy_args or {})
    registry.build(policy, policy_args)  # fail here, once, on a bad policy or option
    task_ids = tuple(tasks or catalog.task_files(suite))
    for t in task_ids:
        catalog.resolve(t)
    settings = runner.RunSettings(
        policy=policy,
        policy_args=policy_args,
        tasks=task_ids,
        episodes=episodes,
        seed=seed,
        step_timeout=step_timeout,
        max_steps=runner.resolve_max_steps(task_ids, max_steps),
        video=video,
    )
    info = manifest(settings)
    records = runner.run(
        settings,
        out,
        workers=workers,
        backend=backend,
        resume=resume,
        manifest=info,
        progress=progress,
        ray_address=ray_address,
    )
    return summary.write_outputs(out, records, policy, task_ids, info)
