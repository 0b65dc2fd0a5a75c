"""The one runner behind ``occbench score``: policy x tasks x init states -> episodes.jsonl.

Episodes run in worker processes (spawned, never forked: a GL context does not survive
a fork), each building its own env and policy. Episode i of a task starts from init
state i (wrapping), so the set of episodes never depends on ``--workers``; records are
appended to ``episodes.jsonl`` as each episode ends, so a killed run keeps them and
``resume`` runs only the missing ones. A worker that stops answering (a policy stuck
in native code, past the step timeout) is killed and replaced; its episode is recorded
with the reason. Loading (the worker's imports, the policy's construction, an env's
build) is not charged to the step timeout but to the load timeout: a worker that has
not loaded by then stops the run, which ``--resume`` finishes.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import queue
import time
from collections import deque
from collections.abc import Iterator
from contextlib import closing, contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from occbench import catalog, protocol
from occbench.atomic import write_atomic
from occbench.errors import OccbenchError
from occbench.eval.episode import EpisodeRecord, EpisodeSpec, lost_record
from occbench.eval.errors import RunError
from occbench.progress import tqdm
from occbench.tether import starting_workers

EPISODES_FILE = "episodes.jsonl"
RUN_FILE = "run.json"
HANG_GRACE_S = 30.0
LOAD_TIMEOUT_S = 600.0
"""Seconds a worker may take to load (imports, policy, env) by default (``--load-timeout``)."""


@dataclass(frozen=True)
class RunSettings:
    """Everything that decides which episodes a run has and how they are played."""

    policy: str
    policy_args: dict[str, str] = field(default_factory=dict)
    tasks: tuple[str, ...] = ()
    episodes: int = 50
    seed: int = 0
    step_timeout: float = protocol.STEP_TIMEOUT_S
    max_steps: dict[str, int] = field(default_factory=dict)
    video: bool = False
    isolation: str = "none"
    """Where the policy runs: ``process`` (its own, see ``occbench.eval.isolation``) or
    ``none`` (the worker's); ``score`` resolves its ``--isolation auto`` to one of them."""
    load_timeout: float = LOAD_TIMEOUT_S
    """Seconds a worker may take to load before the run stops (not part of the protocol:
    a run is resumed under another)."""

    def protocol(self) -> dict[str, Any]:
        """The settings a comparison between runs depends on."""
        d = asdict(self)
        d.pop("video")
        d.pop("load_timeout")
        return d


def episode_specs(settings: RunSettings) -> list[EpisodeSpec]:
    """The run's episodes: for each task, episode i from init state i (wrapping), seed + i."""
    specs = []
    for task in settings.tasks:
        n_init = catalog.task_info(task).init_states
        for i in range(settings.episodes):
            specs.append(
                EpisodeSpec(
                    task,
                    i,
                    protocol.init_index(i, n_init),
                    protocol.episode_seed(settings.seed, i),
                    settings.max_steps[task],
                )
            )
    return specs


def resolve_max_steps(tasks: tuple[str, ...], override: int | None = None) -> dict[str, int]:
    """Each task's max steps from its suite's metadata (or one override for all)."""
    out = {}
    for task in tasks:
        steps = override if override is not None else catalog.task_info(task).max_steps
        if steps is None:
            raise RunError(
                f"task {task!r} has no max_steps in its suite metadata: run "
                f"`occbench init-states --tasks {task} --calibrate` or pass --max-steps"
            )
        out[task] = int(steps)
    return out


def read_records(out: Path) -> list[EpisodeRecord]:
    """Every complete record of a run folder (a torn last line is ignored)."""
    path = out / EPISODES_FILE
    records = []
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                records.append(EpisodeRecord.from_json(json.loads(line)))
            except (json.JSONDecodeError, TypeError):
                continue
    return records


def _drop_torn_line(path: Path) -> None:
    """Cut a last line that a killed run left half-written, so appends start clean."""
    if not path.is_file():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


RESUME_PINS = ("task_sha256", "model_hash", "init_state_sha256")
"""Manifest keys a resumed run must still match, task by task: its episodes come from one
task file, one model and one init-state file."""


def _previous_run(run_file: Path) -> dict[str, Any]:
    """The ``run.json`` of a folder to resume, refused in one line if it is not one."""
    try:
        previous = json.loads(run_file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise RunError(
            f"{run_file} is not readable JSON ({exc}): nothing to resume; use another --out"
        ) from None
    if not isinstance(previous, dict) or not isinstance(previous.get("settings"), dict):
        raise RunError(f"{run_file} has no settings: nothing to resume; use another --out")
    return previous


def check_resume_pins(out: Path, previous: dict[str, Any], manifest: dict[str, Any]) -> None:
    """Refuse a resume whose task files, models or init states changed since the run began."""
    before = previous.get("manifest")
    before = before if isinstance(before, dict) else {}
    for key in RESUME_PINS:
        if key not in manifest:
            continue  # a run that pins nothing (criticality's private runs)
        then = before.get(key)
        if not isinstance(then, dict):
            raise RunError(
                f"{out}: --resume: {RUN_FILE} does not record {key}, so the episodes there "
                "cannot be shown to match; use another --out"
            )
        for task, now in manifest[key].items():
            if then.get(task) != now:
                raise RunError(
                    f"{out}: --resume: {task}'s {key} is {str(now)[:12]} now, "
                    f"{str(then.get(task))[:12]} when the run began; its episodes would mix "
                    "two versions: use another --out"
                )


def prepare_out(out: Path, settings: RunSettings, resume: bool, manifest: dict[str, Any]) -> set:
    """Create or reopen a run folder; the (task, episode) pairs already done."""
    out.mkdir(parents=True, exist_ok=True)
    run_file = out / RUN_FILE
    if run_file.is_file():
        if not resume:
            raise RunError(
                f"{out} already holds a run: pass --resume to finish it, or another --out"
            )
        previous = _previous_run(run_file)
        previous["settings"].setdefault("isolation", "none")  # runs from before isolation
        if previous["settings"] != json.loads(json.dumps(settings.protocol())):
            raise RunError(f"{out}: --resume with other settings than the run there ({run_file})")
        check_resume_pins(out, previous, json.loads(json.dumps(manifest, default=str)))
    _drop_torn_line(out / EPISODES_FILE)
    done = {(r.task, r.episode) for r in read_records(out)}
    if not run_file.is_file():
        if done:
            raise RunError(
                f"{out}: {EPISODES_FILE} without {RUN_FILE}: not an occbench run folder"
            )
        payload = {"settings": settings.protocol(), "manifest": manifest}
        write_atomic(run_file, json.dumps(payload, indent=2, default=str) + "\n")
    return done


LOCK_FILE = ".lock"
"""The file in a run folder that a run holds locked (``flock``) while it writes there."""


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the run folder ``out`` for this process: a second run into it is refused."""
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
            raise RunError(
                f"{out}: another run (pid {holder}) is writing into this folder; wait for it "
                "to end, or use another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)  # closing the file releases the lock


@dataclass(frozen=True)
class RunStop:
    """What a worker returns instead of a record when the policy cannot play any more.

    The episode ``spec`` was not played and is not recorded; the run stops with ``reason``
    and ``--resume`` finishes it (a policy server that went away and came back).
    """

    spec: EpisodeSpec
    reason: str


class EpisodeWorker:
    """Plays a run's episodes in one process: the policy built once, the env per task.

    The local pool runs one in each spawned process, the Ray pool one in each actor,
    so both produce the same records.
    """

    def __init__(self, settings: RunSettings, video_dir: str | None = None) -> None:
        import occbench  # noqa: F401  (GL backend before mujoco)
        from occbench.eval import isolation

        self.settings, self.video_dir = settings, video_dir
        self.policy, _ = isolation.open_policy(
            settings.policy, settings.policy_args, settings.isolation
        )
        self.env: Any = None
        self.task: str | None = None

    def _env_for(self, task: str) -> Any:
        from occbench.env import OccEnv
        from occbench.scene import ring

        if self.task != task:
            self.close()
            needs = self.policy.needs
            self.env = OccEnv(
                task,
                cameras=needs.cameras,
                image_size=needs.image_size,
                sim_state=needs.sim_state,
                extra_cameras=ring.named(needs.cameras),
            )
            self.task = task
        return self.env

    def run(
        self, spec: EpisodeSpec, on_step: Any = None, on_load: Any = None
    ) -> EpisodeRecord | RunStop:
        """Play one episode (``on_step``: called after every step, the hang watchdog's beat;
        ``on_load``: called before the env and the policy's process are (re)built, which
        the watchdog gives the load timeout, and ``on_step`` after).

        A policy that cannot play any more (``PolicyUnavailable`` from its ``reset``, or it
        no longer starts) gives a ``RunStop`` instead of a record.
        """
        from occbench.eval.episode import run_episode
        from occbench.eval.isolation import PolicyProcess
        from occbench.policies.registry import PolicyError
        from occbench.protocol import PolicyUnavailable

        if on_load is not None:
            on_load()
        env = self._env_for(spec.task)
        frames: list | None = [] if self.video_dir else None
        try:
            if isinstance(self.policy, PolicyProcess):
                self.policy.revive()  # after a lost one: a fresh process, not charged to a step
            if on_step is not None:
                on_step()
            record = run_episode(
                env,
                self.policy,
                spec,
                step_timeout=self.settings.step_timeout,
                on_step=on_step,
                frames=frames,
            )
        except (PolicyUnavailable, PolicyError) as exc:
            return RunStop(spec, str(exc))
        if self.video_dir and frames:
            from occbench.eval.video import write_episode_video

            write_episode_video(
                Path(self.video_dir) / f"{spec.task}_{spec.episode:03d}.mp4",
                frames,
                record.as_json(),
                instruction=env.problem.language,
                max_steps=spec.max_steps,
            )
        return record

    def close(self) -> None:
        """Free the env (the policy stays)."""
        if self.env is not None:
            self.env.close()
            self.env, self.task = None, None

    def stop(self) -> None:
        """Free the env and end the policy's own process, if it has one."""
        from occbench.eval import isolation

        self.close()
        isolation.close(self.policy)


class Watch:
    """When the parent must next hear from a worker (a deadline shared with it), and whether
    the worker is loading then (its deadline is the load timeout's) or playing."""

    def __init__(self, ctx: Any, settings: RunSettings) -> None:
        self.deadline, self.loading = ctx.Value("d", 0.0), ctx.Value("b", 1)
        self.step_limit = settings.step_timeout + HANG_GRACE_S
        self.load_limit = settings.load_timeout
        self.load()

    def load(self) -> None:
        """The worker starts loading: it has the load timeout."""
        self._set(self.load_limit, loading=True)

    def step(self) -> None:
        """The worker played a step (or starts an episode): it has the step limit."""
        self._set(self.step_limit, loading=False)

    def _set(self, seconds: float, loading: bool) -> None:
        with self.deadline.get_lock():
            self.deadline.value, self.loading.value = time.time() + seconds, loading

    def extend(self) -> None:
        """An episode was handed over: at least the step limit from now (a worker still
        loading keeps the load timeout's deadline: handing it work does not give it more)."""
        with self.deadline.get_lock():
            if not self.loading.value:
                self.deadline.value = max(self.deadline.value, time.time() + self.step_limit)

    def late(self) -> str | None:
        """Why the worker is past its deadline (None if it is not)."""
        if time.time() <= self.deadline.value:
            return None
        if self.loading.value:
            return (
                f"a worker took longer than the load timeout ({self.load_limit:g} s) to load the "
                "policy and the env; killed (a slow policy: raise --load-timeout)"
            )
        return (
            f"worker hung for more than {self.step_limit:g} s (step timeout + "
            f"{HANG_GRACE_S:g} s); killed"
        )


def _local_worker(
    settings: RunSettings, tasks_q: Any, results_q: Any, watch: Watch, video_dir: str | None
) -> None:
    """A spawned worker process: episodes from its queue until told to stop.

    It ignores Ctrl-C (``occbench.tether``), so a KeyboardInterrupt here is the policy's.
    """
    try:
        worker = EpisodeWorker(settings, video_dir)
    except BaseException as exc:  # it started in the parent, not here: say why
        spec = tasks_q.get()
        reason = str(exc) if isinstance(exc, OccbenchError) else f"{type(exc).__name__}: {exc}"
        if spec is not None:
            results_q.put(RunStop(spec, f"the policy failed to start in a worker: {reason}"))
        return
    while True:
        spec = tasks_q.get()
        if spec is None:
            break
        results_q.put(worker.run(spec, on_step=watch.step, on_load=watch.load))
    worker.stop()


class _Slot:
    """One worker process with its own task queue, so a lost worker's episode is known."""

    def __init__(self, pool: LocalPool, results: Any) -> None:
        self.pool, self.results = pool, results
        self.spec: EpisodeSpec | None = None
        self._start()

    def _start(self) -> None:
        ctx = self.pool.ctx
        self.tq = ctx.Queue()
        self.watch = Watch(ctx, self.pool.settings)
        self.proc = ctx.Process(
            target=_local_worker,
            args=(self.pool.settings, self.tq, self.results, self.watch, self.pool.video_dir),
            daemon=True,
        )
        with starting_workers():
            self.proc.start()

    def assign(self, spec: EpisodeSpec) -> None:
        self.spec = spec
        self.watch.extend()
        self.tq.put(spec)

    def failure(self) -> tuple[str, bool] | None:
        """Why the worker is lost, and whether it was loading (None if it is not lost)."""
        if not self.proc.is_alive():
            return f"worker died (exit code {self.proc.exitcode})", False
        late = self.watch.late()
        return None if late is None else (late, bool(self.watch.loading.value))

    def replace(self) -> None:
        self.proc.kill()
        self.proc.join(timeout=10)
        self.spec = None
        self._start()

    def kill(self) -> None:
        self.proc.kill()
        self.proc.join(timeout=10)

    def stop(self) -> None:
        if self.proc.is_alive():
            self.tq.put(None)
            self.proc.join(timeout=30)
        if self.proc.is_alive():
            self.proc.kill()


class LocalPool:
    """N spawned worker processes on this machine, with a hang watchdog."""

    def __init__(self, settings: RunSettings, workers: int, video_dir: Path | None) -> None:
        self.settings, self.n = settings, max(1, workers)
        self.ctx = mp.get_context("spawn")
        self.video_dir = str(video_dir) if video_dir else None

    def run(self, specs: list[EpisodeSpec]) -> Iterator[EpisodeRecord | RunStop]:
        """Records as episodes end (in completion order)."""
        pending = deque(specs)
        results = self.ctx.Queue()
        slots = [_Slot(self, results) for _ in range(min(self.n, len(pending)))]
        try:
            while pending or any(s.spec for s in slots):
                for s in slots:
                    if s.spec is None and pending:
                        s.assign(pending.popleft())
                try:
                    record = results.get(timeout=0.5)  # blocks: the parent costs no CPU
                except queue.Empty:
                    record = None
                if record is not None:
                    done = record.spec if isinstance(record, RunStop) else record
                    for s in slots:
                        if s.spec and (s.spec.task, s.spec.episode) == (done.task, done.episode):
                            s.spec = None
                    yield record
                for s in slots:  # a dead or hung worker, whether or not others are busy
                    lost, failure = s.spec, s.spec is not None and s.failure()
                    if failure and lost is not None:
                        why, loading = failure
                        s.replace()
                        yield RunStop(lost, why) if loading else lost_record(lost, why)
        except BaseException:  # Ctrl-C, SIGTERM: the episodes in progress are dropped
            for s in slots:
                s.kill()
            raise
        for s in slots:
            s.stop()


class RayPool:
    """N Ray actors, each an ``EpisodeWorker``, fed episodes as they free up."""

    def __init__(
        self, settings: RunSettings, workers: int, video_dir: Path | None, address: str | None
    ) -> None:
        from occbench import parallel

        self.ray = parallel.connect(address, RunError)
        self.settings, self.n = settings, max(1, workers)
        self.video_dir = str(video_dir) if video_dir else None

    def run(self, specs: list[EpisodeSpec]) -> Iterator[EpisodeRecord | RunStop]:
        """Records as episodes end; an actor that dies costs its episode."""
        from occbench import parallel

        def failed(spec: EpisodeSpec, exc: Exception) -> EpisodeRecord:
            return lost_record(spec, f"ray worker failed: {type(exc).__name__}")

        worker = (EpisodeWorker, (self.settings, self.video_dir))
        yield from parallel.run_on_actors(self.ray, worker, specs, self.n, failed)


def append_record(out: Path, record: EpisodeRecord) -> None:
    """Append one line and make it durable before the next episode starts."""
    with open(out / EPISODES_FILE, "a") as f:
        f.write(json.dumps(record.as_json()) + "\n")
        f.flush()
        os.fsync(f.fileno())


def run(
    settings: RunSettings,
    out: str | Path,
    *,
    workers: int = 1,
    backend: str = "local",
    resume: bool = False,
    manifest: dict[str, Any] | None = None,
    progress: bool = True,
    ray_address: str | None = None,
) -> list[EpisodeRecord]:
    """Run (or finish) a scoring run into ``out``; returns every record of the run."""
    out = Path(out)
    with locked(out):
        return _run_locked(settings, out, workers, backend, resume, manifest, progress,
                           ray_address)  # fmt: skip


def _run_locked(
    settings: RunSettings,
    out: Path,
    workers: int,
    backend: str,
    resume: bool,
    manifest: dict[str, Any] | None,
    progress: bool,
    ray_address: str | None,
) -> list[EpisodeRecord]:
    done = prepare_out(out, settings, resume, manifest or {})
    specs = [s for s in episode_specs(settings) if (s.task, s.episode) not in done]
    video_dir = out / "videos" if settings.video else None
    if video_dir:
        video_dir.mkdir(exist_ok=True)
    if backend == "ray":
        pool: Any = RayPool(settings, workers, video_dir, ray_address)
    elif backend == "local":
        pool = LocalPool(settings, workers, video_dir)
    else:
        raise RunError(f"unknown backend {backend!r}; use local or ray")
    total = len(specs) + len(done)
    wins = sum(r.success for r in read_records(out))
    bar = tqdm(
        total=total,
        initial=len(done),
        desc=f"score {settings.policy}",
        disable=not progress,
        unit="ep",
    )
    with closing(pool.run(specs)) as results:  # a stop ends the pool: its workers go too
        for record in results:
            if isinstance(record, RunStop):
                bar.close()
                raise RunError(
                    f"the run stopped before {record.spec.task} episode {record.spec.episode}: "
                    f"{record.reason}; {bar.n} episodes are recorded in {out}: when the policy "
                    "is back, finish with --resume"
                )
            append_record(out, record)
            wins += record.success
            bar.set_postfix(success=f"{wins}/{bar.n + 1}", refresh=False)  # shown by update
            bar.update(1)
    bar.close()
    return read_records(out)
