"""A collection session: episodes from a device into a dataset until enough are kept.

``collect(config)`` builds the env, opens (or resumes) the dataset, opens the
device, the live view and the raw log, then records episodes: a kept one is saved
at once (in a worker thread, its progress on the live view; a failed save keeps its
frames under ``DATASET_DIR/raw/unsaved/`` and the session goes on), a discarded
or timed-out one moves on to the next init state, a restarted
one begins again from the same init state. Ctrl-C, a lost device or a crash drop
the episode in progress only; everything is closed on the way out.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from occbench.collect import registry
from occbench.collect.errors import CollectError
from occbench.collect.live import LiveView, open_view
from occbench.collect.mcap_log import INFO, WARNING, SessionLog
from occbench.collect.recorder import (
    DISCARDED,
    HOLD_STEPS,
    HZ,
    QUITTED,
    RESTARTED,
    TIMED_OUT,
    EpisodeStart,
    RecorderConfig,
    record_episode,
)
from occbench.collect.saving import save_kept
from occbench.collectors.base import Device, DeviceError
from occbench.dataset.format import DemoDataset
from occbench.dataset.sidecar import DatasetSpec
from occbench.env import STATE_SPEC, OccEnv
from occbench.options import check_out, check_range
from occbench.scene.render import MAX_IMAGE_SIZE
from occbench.view import PORT

CAMERAS = ("agentview", "wrist")
DEFAULT_IMAGE_SIZE = 128
INIT_MODES = ("fixed", "sampled")
UNPACED_FALLBACK_STEPS = 600


@dataclass(frozen=True)
class CollectConfig:
    """A collection session.

    Attributes:
        task: task id (or ``.bddl`` path).
        out: the dataset folder.
        device: spacemouse, keyboard, web, scripted (entry points of ``occbench.devices``)
            or ``package.module:Class``.
        episodes: episodes the dataset holds when the session ends: with resume, the
            total to reach (as score's --episodes), not a number to add.
        device_options: ``KEY=VALUE`` options of the device's ``Config`` (repeatable).
        resume: add to the dataset at ``out``; without it ``out`` must not exist.
        init: ``fixed`` (the task's stored init states, in turn) or ``sampled`` (fresh seeds).
        seed: the first seed when ``init`` is ``sampled``.
        mcap: write the session's raw MCAP log here (None: no log; a folder: a new file in
            it; the option alone: DATASET_DIR/raw/session-<time>.mcap).
        view: live view: ``auto``, ``viser`` (or ``web``: the 3D page), ``window``, ``terminal``
            or ``none``.
        view_port: port of a viser live view the session starts itself.
        realtime: hold the loop to 20 Hz (None: what the device prefers; the expert runs unpaced).
        max_steps: steps after which an episode times out (None: the task's max steps for an
            unpaced device, no limit for a person).
        keep_timeouts: keep timed-out episodes (marked unsuccessful) instead of dropping them.
        image_size: height and width of the recorded images (None: the conventions' size,
            256 for ``libero``; 128 for ``occbench``).
        conventions: how the dataset keys and orients its images: ``occbench`` (upright,
            ``observation.images.<camera>``) or ``libero`` (LeRobot's LIBERO datasets:
            ``observation.images.image``/``image2``, rotated as LeRobot presents them).
        hold_steps: consecutive successful steps after which an episode is kept.
        max_attempts: episodes to try before giving up (None: no limit for a person,
            three per wanted episode for an unpaced device, whose failures repeat).
    """

    task: str
    out: Path = field(metadata={"metavar": "DATASET_DIR"})
    device: str = "keyboard"
    episodes: int = 1
    device_options: dict[str, str] = field(default_factory=dict, metadata={"flag": "--device-arg"})
    resume: bool = False
    init: str = field(default="fixed", metadata={"choices": ("fixed", "sampled")})
    seed: int = 0
    mcap: Path | None = field(default=None, metadata={"const": "", "metavar": "PATH"})
    view: str = field(
        default="auto", metadata={"choices": ("auto", "viser", "web", "window", "terminal", "none")}
    )
    view_port: int = PORT
    realtime: bool | None = None
    max_steps: int | None = None
    keep_timeouts: bool = field(default=False, metadata={"cli": False})
    image_size: int | None = None
    hold_steps: int = field(default=HOLD_STEPS, metadata={"cli": False})
    max_attempts: int | None = None
    conventions: str = "occbench"

    def __post_init__(self) -> None:
        from occbench.dataset.conventions import get

        size = get(self.conventions).image_size or DEFAULT_IMAGE_SIZE  # unknown: one line
        if self.image_size is None:
            object.__setattr__(self, "image_size", size)
        check_range("--episodes", self.episodes, 1, 100_000)
        check_range("--max-steps", self.max_steps, 1, 100_000, optional=True)
        check_range("--max-attempts", self.max_attempts, 1, 1_000_000, optional=True)
        check_range("--image-size", self.image_size, 16, MAX_IMAGE_SIZE)
        check_range("--view-port", self.view_port, 1, 65535)
        check_out("--out", Path(self.out), resume=self.resume)


@dataclass(frozen=True)
class CollectSummary:
    """What a session did.

    Attributes:
        out: the dataset folder.
        attempts: episodes started.
        kept: episodes saved.
        discarded: episodes the operator dropped.
        restarted: episodes the operator restarted from their init state.
        timed_out: episodes that reached the step limit (and were dropped).
        total_episodes: episodes in the dataset now.
        interrupted: the session ended by Ctrl-C (the episode in progress was dropped).
        mcap: the raw log written, if any.
        step_ms_p50: median control-step time.
        step_ms_p99: 99th percentile control-step time.
        recovered: what was done about a save cut short by an earlier session, if any.
        unsaved: where the frames of kept episodes whose save failed were written.
    """

    out: Path
    attempts: int
    kept: int
    discarded: int
    restarted: int
    timed_out: int
    total_episodes: int
    interrupted: bool
    mcap: Path | None
    step_ms_p50: float
    step_ms_p99: float
    recovered: str | None = None
    unsaved: tuple[Path, ...] = ()


def spec_for(
    env: OccEnv,
    task_id: str,
    cameras: tuple[str, ...] = CAMERAS,
    fps: int = int(HZ),
    conventions: str = "occbench",
) -> DatasetSpec:
    """The dataset description of what this env records, keyed as ``conventions`` says."""
    return DatasetSpec(
        task_id=task_id,
        task_sha256=env.problem.sha256,
        model_hash=env.model_hash,
        state_size=len(env.get_state()),
        state_spec=str(STATE_SPEC.name),
        cameras=tuple(cameras),
        image_size=env.image_size,
        fps=fps,
        instruction=env.problem.language,
        conventions=conventions,
    )


def _task_id(task: str) -> str:
    return Path(task).stem if task.endswith(".bddl") else task


def _default_max_steps(task: str) -> int:
    from occbench import catalog

    try:
        return catalog.task_info(task).max_steps or UNPACED_FALLBACK_STEPS
    except (catalog.TaskNotFoundError, OSError):
        return UNPACED_FALLBACK_STEPS


class _Starts:
    """The init state of each new episode: fixed states in turn, or fresh seeds."""

    def __init__(self, mode: str, first: int, count: int | None) -> None:
        self.mode, self.next, self.count = mode, first, count

    def current(self) -> EpisodeStart:
        if self.mode == "fixed":
            assert self.count
            return EpisodeStart(init_index=self.next % self.count)
        return EpisodeStart(seed=self.next)

    def advance(self) -> None:
        self.next += 1


def _starts(config: CollectConfig, env: OccEnv, records: list[dict[str, Any]]) -> _Starts:
    if config.init not in INIT_MODES:
        raise CollectError(f"--init must be one of {', '.join(INIT_MODES)}, got {config.init!r}")
    if config.init == "fixed":
        if env.init_states is None:
            env.init_states = env.load_init_states()  # refuses states of another model
        done = [r["init_index"] for r in records if r.get("init_index") is not None]
        return _Starts("fixed", done[-1] + 1 if done else 0, len(env.init_states))
    done = [r["seed"] for r in records if r.get("seed") is not None]
    return _Starts("sampled", done[-1] + 1 if done else config.seed, None)


def _mcap_path(config: CollectConfig) -> Path | None:
    if config.mcap is None:
        return None
    path = Path(config.mcap)
    if path.suffix == ".mcap":
        return path
    return path / time.strftime("session-%Y%m%d-%H%M%S.mcap", time.gmtime())


@dataclass
class _Tally:
    """What happened to the episodes of a session so far."""

    attempts: int = 0
    counts: dict[str, int] = field(
        default_factory=lambda: {DISCARDED: 0, RESTARTED: 0, TIMED_OUT: 0}
    )
    step_ms: list[np.ndarray] = field(default_factory=list)
    unsaved: list[Path] = field(default_factory=list)


def _episodes(
    config: CollectConfig,
    env: OccEnv,
    device: Device,
    dataset: DemoDataset,
    view: LiveView,
    log: SessionLog | None,
    tally: _Tally,
) -> None:
    """Record until enough episodes are kept, the operator quits or the attempts run out."""
    task_id = _task_id(config.task)
    starts = _starts(config, env, dataset.records)
    wanted = config.episodes  # in the dataset, in total (a resume reaches the same number)
    max_steps, max_attempts = config.max_steps, config.max_attempts
    if not device.paced:  # the expert: a failure repeats, so bound both
        max_steps = max_steps or _default_max_steps(config.task)
        max_attempts = max_attempts or 3 * max(0, wanted - dataset.num_episodes)
    realtime = device.paced if config.realtime is None else config.realtime
    rconfig = RecorderConfig(
        config.hold_steps, HZ, realtime, max_steps, config.keep_timeouts, CAMERAS
    )
    sinks = tuple(s for s in (view, log) if s is not None)
    last = ""  # what became of the previous episode, repeated on the page until the next one
    while dataset.num_episodes < wanted:
        if max_attempts is not None and tally.attempts >= max_attempts:
            view.status(f"giving up after {tally.attempts} attempts")
            return
        tally.attempts += 1
        start = starts.current()
        where = (
            f"init state {start.init_index}"
            if start.init_index is not None
            else f"seed {start.seed}"
        )
        text = (
            f"episode attempt {tally.attempts} from {where} "
            f"({dataset.num_episodes}/{wanted} in the dataset)"
        )
        view.status(f"{text}; last episode: {last}" if last else text)
        if log is not None:
            log.begin_episode(tally.attempts, text)
        ep = record_episode(env, device, task_id, start, rconfig, sinks)  # type: ignore[arg-type]
        tally.step_ms.append(ep.step_ms)
        if ep.kept:
            saved = save_kept(dataset, ep, config.device, view.status)
            note = saved.note if saved.index is None else f"{saved.note}, success {ep.success}"
            if saved.unsaved is not None:
                tally.unsaved.append(saved.unsaved)
            starts.advance()
        elif ep.outcome == QUITTED:
            note = "quit: the episode in progress was dropped"
        else:
            tally.counts[ep.outcome] += 1
            note = f"{ep.outcome} after {len(ep)} steps"
            if ep.outcome != RESTARTED:
                starts.advance()
        view.status(note)
        last = note
        if log is not None:
            log.event(note, INFO if ep.kept and "FAILED" not in note else WARNING)
        if ep.outcome == QUITTED:
            return


def _open_dataset(config: CollectConfig, env: OccEnv) -> DemoDataset:
    spec = spec_for(env, _task_id(config.task), conventions=config.conventions)
    if config.resume:
        return DemoDataset.resume(config.out, spec, env.scene.model_xml)
    return DemoDataset.create(config.out, spec, env.scene.model_xml)


def scripted_demos(
    out: Path,
    task: str,
    episodes: int,
    *,
    max_steps: int | None = None,
    image_size: int | None = 128,
    resume: bool = False,
    conventions: str = "occbench",
) -> CollectSummary:
    """Record ``episodes`` scripted-expert episodes of ``task`` into the dataset ``out``.

    Episodes cut at ``max_steps`` are kept (as unsuccessful): short, real
    demonstrations for tests and benchmarks.
    """
    config = CollectConfig(
        task=task,
        out=Path(out),
        device="scripted",
        episodes=episodes,
        view="none",
        max_steps=max_steps,
        keep_timeouts=max_steps is not None,
        image_size=image_size,
        resume=resume,
        conventions=conventions,
    )
    return collect(config)


def collect(
    config: CollectConfig,
    *,
    env: OccEnv | None = None,
    device: Device | None = None,
    view: LiveView | None = None,
    stream: IO[str] | None = None,
) -> CollectSummary:
    """Run a session; ``env``, ``device`` and ``view`` may be given (tests), else built here."""
    out = stream or sys.stdout
    if device is None:
        device = registry.build(config.device, dict(config.device_options))
    try:
        device.open()
    except DeviceError as exc:
        device.close()
        raise CollectError(str(exc)) from None
    own_env = env is None
    log: SessionLog | None = None
    dataset: DemoDataset | None = None
    tally = _Tally()
    interrupted = False
    before = 0
    try:
        if env is None:
            # no cameras in env.step: the recorder renders them after re-deriving the state
            env = OccEnv(config.task, cameras=(), image_size=config.image_size, sim_state=True)
        if view is None:
            try:
                view = open_view(
                    config.view,
                    CAMERAS,
                    server=getattr(device, "server", None),
                    port=config.view_port,
                    env=env,
                )
            except ValueError as exc:
                raise CollectError(str(exc)) from None
        if getattr(view, "url", None):
            print(f"live view: {view.url}", file=out)  # type: ignore[attr-defined]
        dataset = _open_dataset(config, env)
        before = dataset.num_episodes
        mcap_path = _mcap_path(config)
        if mcap_path is not None:
            log = SessionLog(
                mcap_path,
                CAMERAS,
                {
                    "task_id": _task_id(config.task),
                    "model_hash": env.model_hash,
                    "device": config.device,
                    "dataset": str(config.out),
                },
            )
        print(device.usage(), file=out)
        _episodes(config, env, device, dataset, view, log, tally)
    except KeyboardInterrupt:
        interrupted = True
    except DeviceError as exc:
        saved = dataset.num_episodes - before if dataset is not None else 0
        raise CollectError(
            f"{exc} ({saved} episodes saved this session in {config.out}; "
            "the episode in progress was dropped)"
        ) from None
    finally:
        closers = (
            device.close,
            getattr(view, "close", None),
            getattr(log, "close", None),
            env.close if own_env and env is not None else None,
        )
        for close in closers:
            if close is not None:
                try:
                    close()
                except Exception as exc:  # closing must not hide what happened before
                    print(f"while closing: {exc}", file=sys.stderr)
    if dataset is None:
        raise CollectError(f"interrupted before the dataset at {config.out} was opened")
    times = np.concatenate(tally.step_ms) if tally.step_ms else np.zeros(1)
    return CollectSummary(
        out=Path(config.out),
        attempts=tally.attempts,
        kept=dataset.num_episodes - before,
        discarded=tally.counts[DISCARDED],
        restarted=tally.counts[RESTARTED],
        timed_out=tally.counts[TIMED_OUT],
        total_episodes=dataset.num_episodes,
        interrupted=interrupted,
        mcap=log.path if log is not None else None,
        step_ms_p50=float(np.percentile(times, 50)),
        step_ms_p99=float(np.percentile(times, 99)),
        recovered=dataset.recovered,
        unsaved=tuple(tally.unsaved),
    )
