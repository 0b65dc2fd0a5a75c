"""``occbench leaderboard verify``: play K of a run's episodes again and compare.

A board checks what a run's own files say against each other (``integrity``); a
forgery consistent in all of them (made-up records a real run could have made) is only
caught by playing its episodes again. ``verify`` takes a run folder or a board row,
picks K of its episodes at random (successes first: a forgery that raises a score must
claim successes; never one that ended in an error, whose step count can hang on the
clock), plays each as the runner does (the manifest's policy and options, the
protocol's init state, seed and max steps, on today's task files, models and init
states, which must be the run's), and compares success and step count with the record.
"""

from __future__ import annotations

import random
import secrets
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occbench import catalog, protocol
from occbench.eval import integrity
from occbench.eval.episode import EpisodeRecord
from occbench.eval.integrity import SubmissionError
from occbench.eval.leaderboard import ROW_EPISODES
from occbench.eval.runner import EPISODES_FILE, RUN_FILE, LocalPool, RunSettings, episode_specs

EPISODES = 5
"""Episodes of a run that ``leaderboard verify`` plays again unless told."""


@dataclass(frozen=True)
class VerifyConfig:
    """``occbench leaderboard verify``: play a sample of a run's episodes again.

    Attributes:
        run_dir: a run folder, or a board row's ``.json``.
        episodes: how many of the run's episodes to play again.
        seed: the seed that draws the episodes (default: a fresh random one).
        workers: episodes played at once (processes).
    """

    run_dir: str = field(metadata={"positional": True, "metavar": "RUN_DIR"})
    episodes: int = EPISODES
    seed: int | None = None
    workers: int = 1


@dataclass(frozen=True)
class Check:
    """One episode played again: what its record says and what the re-run gave."""

    task: str
    episode: int
    init_index: int
    seed: int
    recorded: tuple[bool, int]
    replayed: tuple[bool, int]
    error: str | None = None
    """The re-run's error, if it ended in one."""

    @property
    def agrees(self) -> bool:
        """The same success and the same number of steps."""
        return self.error is None and self.recorded == self.replayed

    def line(self) -> str:
        """One line of the report."""

        def outcome(won: bool, steps: int) -> str:
            return f"{'success' if won else 'failure'} in {steps} steps"

        again = outcome(*self.replayed) + (f" ({self.error})" if self.error else "")
        return (
            f"{self.task} episode {self.episode} (init state {self.init_index}, seed "
            f"{self.seed}): recorded {outcome(*self.recorded)}, re-run {again}: "
            + ("agrees" if self.agrees else "DIFFERS")
        )


def load(path: str | Path) -> tuple[dict[str, Any], list[EpisodeRecord], str]:
    """A run folder's (``run.json``, ``episodes.jsonl``) or a board row's (``<row>.json``,
    ``<row>.episodes.jsonl``) manifest and records, and how to name it in a message."""
    path = Path(path)
    if path.is_dir():
        run = integrity.read_json_object(path / RUN_FILE, str(path))
        manifest, settings = run.get("manifest"), run.get("settings")
        if not isinstance(manifest, dict) or not isinstance(settings, dict):
            raise SubmissionError(f"{path}: {RUN_FILE} has no settings or no manifest")
        integrity.check_settings(path, settings, manifest)
        return manifest, integrity.read_records(path), str(path)
    if path.suffix != ".json" or not path.is_file():
        raise SubmissionError(
            f"{path}: neither a run folder nor a board row (submissions/<name>.json)"
        )
    manifest = integrity.read_json_object(path, str(path)).get("manifest")
    if not isinstance(manifest, dict):
        raise SubmissionError(f"{path}: the row has no manifest")
    copy = path.with_name(path.stem + ROW_EPISODES)
    if not copy.is_file():
        raise SubmissionError(f"{path}: the row keeps no episodes ({copy.name} is missing)")
    return manifest, integrity.read_record_file(copy, str(copy)), str(path)


def settings_of(manifest: dict[str, Any], where: str) -> RunSettings:
    """The settings the manifest's episodes were played under (the runner writes both)."""
    proto, policy = manifest.get("protocol"), manifest.get("policy")
    try:
        steps = {str(t): int(n) for t, n in proto["max_steps"].items()}
        settings = RunSettings(
            policy=str(policy["name"]),
            policy_args={str(k): str(v) for k, v in policy["options"].items()},
            tasks=tuple(steps),
            episodes=int(proto["episodes_per_task"]),
            seed=int(proto["seed"]),
            step_timeout=float(proto["step_timeout_s"]),
            max_steps=steps,
        )
    except (KeyError, TypeError, ValueError, AttributeError):
        raise SubmissionError(
            f"{where}: the manifest does not say how its episodes were played (protocol "
            "max_steps, episodes_per_task, seed, step_timeout_s; policy name and options)"
        ) from None
    if proto.get("warmup_steps") != protocol.WARMUP_STEPS or (
        proto.get("control_hz") != protocol.CONTROL_HZ
    ):
        raise SubmissionError(
            f"{where}: played with warm-up {proto.get('warmup_steps')} at "
            f"{proto.get('control_hz')} Hz; occbench plays {protocol.WARMUP_STEPS} at "
            f"{protocol.CONTROL_HZ} Hz, so a re-run would not replay it"
        )
    return settings


def check_inputs(manifest: dict[str, Any], settings: RunSettings, where: str) -> None:
    """Refuse a run whose task files, models or init states are not today's: playing its
    episodes on other inputs would prove nothing."""
    from occbench.eval.score import model_hash

    for task in settings.tasks:
        if catalog.find_task(task) is None:
            raise SubmissionError(f"{where}: task {task!r} is not one occbench ships")
        now = {
            "task_sha256": catalog.load(task).sha256,
            "model_hash": model_hash(task),
            "init_state_sha256": catalog.init_state_sha256(task),
        }
        for key, today in now.items():
            then = manifest.get(key, {}).get(task) if isinstance(manifest.get(key), dict) else None
            if then != today:
                raise SubmissionError(
                    f"{where}: {task}'s {key} is {str(then)[:12]} in the run, {str(today)[:12]} "
                    "today: its episodes cannot be played again here"
                )


def pick(records: list[EpisodeRecord], k: int, seed: int) -> list[EpisodeRecord]:
    """``k`` records drawn at random (``seed``) among those that ended without an error:
    successes first (a score is raised by made-up successes), then failures."""
    rng = random.Random(seed)
    chosen: list[EpisodeRecord] = []
    for won in (True, False):
        pool = sorted((r for r in records if r.error is None and r.success is won),
                      key=lambda r: (r.task, r.episode))  # fmt: skip
        chosen += rng.sample(pool, min(k - len(chosen), len(pool)))
    return chosen


def replay(settings: RunSettings, chosen: list[EpisodeRecord], workers: int) -> Iterator[Check]:
    """Play the chosen episodes again as the runner does (its specs, not the records')."""
    wanted = {(r.task, r.episode): r for r in chosen}
    specs = [s for s in episode_specs(settings) if (s.task, s.episode) in wanted]
    for again in LocalPool(settings, workers, None).run(specs):
        r = wanted[again.task, again.episode]
        yield Check(r.task, r.episode, again.init_index, again.seed, (r.success, r.steps),
                    (again.success, again.steps), again.error)  # fmt: skip


def verify(
    path: str | Path, episodes: int = EPISODES, seed: int | None = None, workers: int = 1
) -> tuple[list[Check], int]:
    """Play ``episodes`` of the run or row at ``path`` again; the checks and the sample seed
    (``seed``, or a fresh random one: a forger must not know which episodes are drawn)."""
    from occbench.eval.score import MAX_WORKERS
    from occbench.options import check_range
    from occbench.policies import registry

    check_range("--workers", workers, 1, MAX_WORKERS)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise SubmissionError(f"--episodes is {episodes!r}; verify plays 1 or more episodes")
    manifest, records, where = load(path)
    settings = settings_of(manifest, where)
    if not records:
        raise SubmissionError(f"{where}: no episodes recorded ({EPISODES_FILE})")
    check_inputs(manifest, settings, where)
    integrity.check_records(Path(where), records, settings.protocol(), list(settings.tasks))
    registry.build(settings.policy, settings.policy_args)  # one line here, not in a worker
    seed = secrets.randbelow(2**31) if seed is None else seed
    chosen = pick(records, episodes, seed)
    if not chosen:
        raise SubmissionError(f"{where}: every episode ended in an error: none to play again")
    checks = sorted(replay(settings, chosen, workers), key=lambda c: (c.task, c.episode))
    return checks, seed
