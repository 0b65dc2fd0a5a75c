"""Work spread over processes or Ray actors, for any step that runs items independently.

A worker class is built once per process (``worker_class(*args)``) and asked
``run(item)`` per item; ``close()`` frees it. ``run_local`` runs it in this process
(one worker) or in N spawned processes; ``run_on_actors`` on N Ray actors after
``connect`` joins ``--ray-address`` (or ``RAY_ADDRESS``), else a local cluster
(``pip install 'occbench[ray]'``). Either way a worker that dies costs its item, which
``failed(item, error)`` turns into a result, and the others go on. Used by score's
runner (actors), ``occbench replay`` and CALVIN's replay.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from occbench.tether import starting_workers


def stop_now(executor: Any) -> None:
    """Cancel what a ``ProcessPoolExecutor`` has not started and kill its processes.

    The processes are taken first: ``shutdown`` forgets them.
    """
    processes = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        proc.kill()
    for proc in processes:
        proc.join(timeout=10)


_WORKER: Any = None


def _init_worker(cls: type, args: tuple[Any, ...]) -> None:
    """Process-pool initializer: this process's worker (tied to its parent, ``tether``)."""
    global _WORKER
    _WORKER = cls(*args)


def _run_item(item: Any) -> Any:
    """Process-pool task: one item on this process's worker."""
    assert _WORKER is not None, "the pool's initializer did not run in this process"
    return _WORKER.run(item)


def run_local(
    worker: tuple[type, tuple[Any, ...]],
    items: list[Any],
    n: int,
    failed: Callable[[Any, Exception], Any],
) -> Iterator[Any]:
    """``worker_class(*args).run(item)`` for every item, here (``n`` 1) or in ``n`` processes.

    Processes are spawned, never forked (a GL context does not survive a fork); results
    come as items end. On Ctrl-C or SIGTERM the items not started are cancelled and the
    processes killed, so no worker goes on writing; a killed parent takes its processes
    with it (``occbench.tether``).
    """
    cls, args = worker
    if n <= 1:
        one = cls(*args)
        try:
            for item in items:
                yield one.run(item)
        finally:
            one.close()
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(
        n, mp_context=mp.get_context("spawn"), initializer=_init_worker, initargs=(cls, args)
    )
    try:
        with starting_workers():  # a pool starts its processes as items are submitted
            futures = {pool.submit(_run_item, item): item for item in items}
        for future in as_completed(futures):
            try:
                yield future.result()
            except BrokenProcessPool as exc:
                yield failed(futures[future], exc)
    except BaseException:
        stop_now(pool)
        raise
    pool.shutdown(wait=True)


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
