"""``--backend ray``: the same episodes on a local or existing Ray cluster.

Each Ray actor is one worker (its own process, env, GL context and policy), running
the same ``run_episode`` as the local pool, so records are identical. Ray connects to
``--ray-address`` (or ``RAY_ADDRESS``) when given, else starts a local cluster. Install with
``pip install 'occbench[ray]'``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from occbench.episode import EpisodeRecord, EpisodeSpec


class _EpisodeWorker:
    """The body of a Ray actor: one env at a time, the policy built once."""

    def __init__(self, settings: Any, video_dir: str | None) -> None:
        import occbench  # noqa: F401  (GL backend before mujoco)
        from occbench.policies import registry

        self.settings, self.video_dir = settings, video_dir
        self.policy, _ = registry.build(settings.policy, settings.policy_args)
        self.env, self.task = None, None

    def run(self, spec: EpisodeSpec) -> EpisodeRecord:
        from occbench.env import OccEnv
        from occbench.episode import run_episode
        from occbench.scene import ring

        needs = self.policy.needs
        if self.task != spec.task:
            if self.env is not None:
                self.env.close()
            self.env = OccEnv(
                spec.task,
                cameras=needs.cameras,
                image_size=needs.image_size,
                sim_state=needs.sim_state,
                extra_cameras=ring.named(needs.cameras),
            )
            self.task = spec.task
        frames: list | None = [] if self.video_dir else None
        record = run_episode(
            self.env, self.policy, spec, step_timeout=self.settings.step_timeout, frames=frames
        )
        if self.video_dir and frames:
            from occbench.video import write_mp4

            write_mp4(Path(self.video_dir) / f"{spec.task}_{spec.episode:03d}.mp4", frames)
        return record


class RayPool:
    """N Ray actors fed episodes as they free up."""

    def __init__(
        self, settings: Any, workers: int, video_dir: Path | None, address: str | None = None
    ) -> None:
        from occbench.runner import RunError

        ray = connect(address, RunError)
        self.ray = ray
        self.settings, self.n = settings, max(1, workers)
        self.video_dir = str(video_dir) if video_dir else None

    def run(self, specs: list[EpisodeSpec]) -> Iterator[EpisodeRecord]:
        """Records as episodes end."""

        def failed(spec: EpisodeSpec, exc: Exception) -> EpisodeRecord:
            why = f"ray worker failed: {type(exc).__name__}"
            return EpisodeRecord(
                spec.task, spec.episode, spec.init_index, spec.seed, False, 0, 0.0, {}, why
            )

        worker = (_EpisodeWorker, (self.settings, self.video_dir))
        yield from run_on_actors(self.ray, worker, specs, self.n, failed)


def connect(address: str | None, error: type[Exception]) -> Any:
    """The ``ray`` module, connected to ``address`` (or ``RAY_ADDRESS``, or a local cluster)."""
    try:
        import ray
    except ImportError:
        raise error("--backend ray needs Ray: pip install 'occbench[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    return ray


def run_on_actors(
    ray: Any,
    worker: tuple[type, tuple[Any, ...]],
    items: list[Any],
    n: int,
    failed: Callable[[Any, Exception], Any],
) -> Iterator[Any]:
    """``worker_class(*args).run(item)`` for every item on ``n`` Ray actors, results as they end.

    An actor that dies costs its item (``failed(item, error)`` is yielded for it) and is
    replaced; the others go on.
    """
    cls, args = worker
    actor_cls = ray.remote(num_cpus=1)(cls)
    actors = [actor_cls.remote(*args) for _ in range(max(1, min(n, len(items))))]
    pending = list(items)
    running: dict[Any, tuple[Any, Any]] = {}
    for actor in actors:
        if pending:
            item = pending.pop(0)
            running[actor.run.remote(item)] = (actor, item)
    while running:
        (ref,), _ = ray.wait(list(running), num_returns=1)
        actor, item = running.pop(ref)
        try:
            yield ray.get(ref)
        except ray.exceptions.RayError as exc:
            yield failed(item, exc)
            actor = actor_cls.remote(*args)
            actors.append(actor)
        if pending:
            nxt = pending.pop(0)
            running[actor.run.remote(nxt)] = (actor, nxt)
    for actor in actors:
        ray.kill(actor)
