"""``occbench score``: run a policy on tasks through the runner, then score the records."""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occbench import catalog, protocol, versions
from occbench.eval import isolation, runner, summary
from occbench.options import check_out, check_range, check_seed, check_unique


def manifest(
    settings: runner.RunSettings, needs: Any = None, info: dict[str, Any] | None = None
) -> dict[str, Any]:
    """What a number depends on: code and library versions, every input, protocol, policy.

    ``needs``: the policy's declared inputs (``policies.base.Needs``); a policy that reads
    the simulator's state (``privileged`` or ``sim_state``) is marked privileged.
    ``info``: what the policy says of itself (its ``run_info()``: a server's metadata).
    The policy's ``isolation`` is the settings' (``process``: it ran in its own process).
    """
    inputs = dataclasses.asdict(needs) if needs is not None else {}
    privileged = bool(inputs.get("privileged") or inputs.get("sim_state"))
    return {
        **versions.manifest(),
        "task_sha256": {t: catalog.load(t).sha256 for t in settings.tasks},
        "model_hash": {t: model_hash(t) for t in settings.tasks},
        "init_state_sha256": {t: catalog.init_state_sha256(t) for t in settings.tasks},
        "suites": suite_provenance(settings.tasks),
        "protocol": {
            "episodes_per_task": settings.episodes,
            "seed": settings.seed,
            "warmup_steps": protocol.WARMUP_STEPS,
            "max_steps": settings.max_steps,
            "init_state": protocol.INIT_STATE_RULE,
            "control_hz": protocol.CONTROL_HZ,
            "step_timeout_s": settings.step_timeout,
        },
        "policy": {
            "name": settings.policy,
            "options": settings.policy_args,
            "inputs": inputs,
            "privileged": privileged,
            "isolation": settings.isolation,
            **({"info": info} if info is not None else {}),
        },
    }


def check_needs(needs: Any) -> None:
    """Refuse, before any episode, a policy asking for a camera or image size no env gives."""
    from occbench.scene.render import MAX_IMAGE_SIZE
    from occbench.scene.ring import named

    if needs is None:
        return
    check_range("the policy's image_size", needs.image_size, 1, MAX_IMAGE_SIZE)
    ring = {spec.name for spec in named(needs.cameras)}
    unknown = [c for c in needs.cameras if c not in ("agentview", "wrist") and c not in ring]
    if unknown:
        raise runner.RunError(
            f"the policy needs cameras {unknown} that no occbench scene has; cameras are "
            "agentview, wrist, ring_<degrees> and overhead"
        )


def check_init_states(task: str) -> None:
    """Refuse, before any episode, a task whose suite keeps init states and has none for it."""
    from occbench.init_states import InitStateError

    path = catalog.init_state_file(task)
    if path is not None and not path.is_file():
        raise InitStateError(
            f"{task}: no init states ({path}); make them with `occbench init-states --tasks {task}`"
        )


def _warn_workers(workers: int, episodes: int) -> None:
    import os
    import sys

    cores = os.cpu_count() or 1
    if workers > episodes:
        print(
            f"note: {workers} workers for {episodes} episodes: {episodes} will work",
            file=sys.stderr,
        )
    elif workers > cores:
        print(f"note: {workers} workers on {cores} cores: they will share them", file=sys.stderr)


def suite_provenance(tasks: tuple[str, ...]) -> dict[str, Any]:
    """Per suite of the run, what pins its data (a registered suite's ``provenance()``)."""
    out: dict[str, Any] = {}
    for task in tasks:
        found = catalog.find_task(task)
        if found is None or found[0].name in out:
            continue
        describe = getattr(found[0], "provenance", None)
        out[found[0].name] = describe() if callable(describe) else {"kind": "folder"}
    return out


def model_hash(task: str) -> str:
    """The hash of the model a task's init states belong to (its compiled scene).

    Read from the stored init states of a folder suite; built once otherwise.
    """
    found = catalog.find_task(task)
    if found is not None and isinstance(found[0], catalog.FolderSuite):
        from occbench import init_states

        path = catalog.init_state_file(task)
        if path is not None and path.is_file():
            return init_states.load(path).model_hash
    return _built_model_hash(str(task))


@functools.cache
def _built_model_hash(task: str) -> str:
    from occbench.build import build_env

    env = build_env(task, cameras=())
    try:
        return env.model_hash
    finally:
        env.close()


@dataclass(frozen=True)
class ScoreConfig:
    """A scoring run: which policy, on which tasks, how many episodes, where to.

    Attributes:
        policy: a policy name (see ``occbench policies``) or ``package.module:Class``.
        policy_args: ``KEY=VALUE`` options of the policy's ``Config`` (repeatable).
        suite: the suite whose tasks are scored (when no tasks are given): ``occlusion-lite``
            (built-in objects, the official board's) or ``occlusion`` (LIBERO's world).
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
        load_timeout: seconds a worker may take to load (its imports, the policy's
            construction, an env's build) before the run stops; not charged to
            ``step_timeout``. ``--resume`` finishes a stopped run.
        max_steps: override every task's max steps (default: each task's own).
        isolation: where the policy runs: ``process`` (its own process; it sees only
            observations and returns actions, so it cannot touch the env), ``none`` (the
            env's process), ``auto`` (``process`` unless the policy reads the live
            simulation, like the scripted expert). The vision leaderboard takes only
            ``process`` runs.
    """

    policy: str
    policy_args: dict[str, str] = field(default_factory=dict, metadata={"flag": "--policy-arg"})
    suite: str | None = "occlusion-lite"
    tasks: tuple[str, ...] = ()
    episodes: int = 50
    seed: int = 0
    workers: int = 1
    backend: str = field(default="local", metadata={"choices": ("local", "ray")})
    ray_address: str | None = None
    out: Path = Path("runs/score")
    video: bool = False
    resume: bool = False
    step_timeout: float = protocol.STEP_TIMEOUT_S
    load_timeout: float = runner.LOAD_TIMEOUT_S
    max_steps: int | None = None
    isolation: str = field(default="auto", metadata={"choices": isolation.MODES})

    def __post_init__(self) -> None:
        check_range("--episodes", self.episodes, 1, MAX_EPISODES)
        check_seed("--seed", self.seed)
        check_unique("--tasks", self.tasks)
        check_range("--workers", self.workers, 1, MAX_WORKERS)
        check_range("--max-steps", self.max_steps, 1, MAX_STEPS, optional=True)
        check_range("--step-timeout", self.step_timeout, 1e-3, 86400.0)
        check_range("--load-timeout", self.load_timeout, 1e-3, 86400.0)
        check_out("--out", self.out, resume=self.resume, marker=runner.RUN_FILE)


MAX_EPISODES = 10_000
"""Episodes per task a run may ask for (the protocol's is 50)."""
MAX_WORKERS = 256
MAX_STEPS = 100_000


def score(policy: str, *, progress: bool = True, **options: Any) -> dict[str, Any]:
    """Score ``policy`` (``options``: the fields of ``ScoreConfig``); see ``run_score``."""
    return run_score(ScoreConfig(policy, **options), progress=progress)


def _unsupported(name: str, unsupported: Any, task: str) -> Any:
    """The policy's ``unsupported(task)``; a failure of it is a refusal naming the policy."""
    from occbench.errors import OccbenchError

    try:
        return unsupported(task)
    except OccbenchError:
        raise
    except Exception as exc:
        failed = isinstance(exc, isolation.PolicyFailed)  # its reason has the type already
        reason = str(exc) if failed else f"{type(exc).__name__}: {exc}"
        raise runner.RunError(
            f"--policy {name}: its unsupported({task!r}) failed: {reason}"
        ) from None


def _run_info(policy: Any) -> dict[str, Any] | None:
    """The policy's ``run_info()`` (a policy in its own process has it as ``info``)."""
    if isinstance(policy, isolation.PolicyProcess):
        return policy.info
    get = getattr(policy, "run_info", None)
    return dict(get()) if callable(get) else None


def run_score(config: ScoreConfig, *, progress: bool = True) -> dict[str, Any]:
    """Run ``config``; write episodes.jsonl, summary.json, table.md and success.png in its out."""
    policy_args = dict(config.policy_args)
    task_ids = tuple(config.tasks or catalog.task_files(config.suite))
    for t in task_ids:
        catalog.resolve(t)
    # one id per task in the run's records (occlusion-lite/<stem> is recorded as <stem>)
    task_ids = tuple(catalog.canonical_id(t) for t in task_ids)
    check_unique("--tasks (as the run records them)", task_ids)
    # fail here, once, on a bad policy; isolated, this process never imports its code
    policy, mode = isolation.open_policy(config.policy, policy_args, config.isolation)
    try:
        check_needs(getattr(policy, "needs", None))
        unsupported = getattr(policy, "unsupported", None)
        for t in task_ids if callable(unsupported) else ():
            why = _unsupported(config.policy, unsupported, t)
            if why:
                raise runner.RunError(f"--policy {config.policy}: {why}")
        needs = getattr(policy, "needs", None)
        run_info = _run_info(policy)
    finally:
        isolation.close(policy)
    for t in task_ids:
        check_init_states(t)
    _warn_workers(config.workers, config.episodes * len(task_ids))
    settings = runner.RunSettings(
        policy=config.policy,
        policy_args=policy_args,
        tasks=task_ids,
        episodes=config.episodes,
        seed=config.seed,
        step_timeout=config.step_timeout,
        max_steps=runner.resolve_max_steps(task_ids, config.max_steps),
        video=config.video,
        isolation=mode,
        load_timeout=config.load_timeout,
    )
    info = manifest(settings, needs, run_info)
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
