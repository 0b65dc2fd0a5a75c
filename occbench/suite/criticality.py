"""The criticality certificate: hiding the cue matters only if acting needs it.

For each task, over its init states (or the first ``states`` of them):

* ``cue_spread_cm`` / ``cue_spread_deg``: how far the cue's place moves
  (``occbench.scene.cue.spread``: the largest distance between two of its positions,
  the smallest arc holding its yaws);
* ``expert``: the sighted scripted expert's success rate (at least ``EXPERT_MIN``);
* ``cue_blind``: the same expert reading the cue at its mean place over the init states
  (``--policy scripted --policy-arg cue=mean``; at most ``CUE_BLIND_MAX``);
* ``replay_blind``: the expert's actions from init state i + 1 played open loop from
  init state i (``--policy replay --policy-arg shift=1``; at most ``REPLAY_BLIND_MAX``).

The three success rates are scored as ``occbench score`` scores (``run_score``: init
states, warm-up, max steps, one episode per init state, the manifest), into run folders.
A task is action-critical when the three bounds hold: the expert that sees the cue
succeeds, and the two that act on where it usually is do not.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occbench.suite.errors import CriticalityError

EXPERT_MIN = 0.90
CUE_BLIND_MAX = 0.25
REPLAY_BLIND_MAX = 0.20

POLICIES: dict[str, tuple[str, dict[str, str]]] = {
    "expert": ("scripted", {}),
    "cue_blind": ("scripted", {"cue": "mean"}),
    "replay_blind": ("replay", {"shift": "1"}),
}
"""Each measured rate: the registered policy and its options."""


@dataclass
class Criticality:
    """One task's criticality certificate."""

    task_id: str
    cue: str
    spread_cm: float
    spread_deg: float
    states: int
    successes: dict[str, int] = field(default_factory=dict)
    """Measured rate name (``expert``, ``cue_blind``, ``replay_blind``) -> successes."""
    runs: dict[str, str] = field(default_factory=dict)
    """Rate name -> the run folder it was scored into (kept only when asked)."""

    def rate(self, name: str) -> float:
        """Success rate of one of the measured policies over the init states."""
        return self.successes[name] / self.states

    def checks(self) -> dict[str, dict[str, Any]]:
        """Each bound: measured value, bound, whether it holds."""
        return {
            "expert": {"value": self.rate("expert"), "min": EXPERT_MIN,
                       "ok": self.rate("expert") >= EXPERT_MIN},
            "cue_blind": {"value": self.rate("cue_blind"), "max": CUE_BLIND_MAX,
                          "ok": self.rate("cue_blind") <= CUE_BLIND_MAX},
            "replay_blind": {"value": self.rate("replay_blind"), "max": REPLAY_BLIND_MAX,
                             "ok": self.rate("replay_blind") <= REPLAY_BLIND_MAX},
        }  # fmt: skip

    @property
    def passed(self) -> bool:
        """The cue is action-critical: every bound holds."""
        return all(c["ok"] for c in self.checks().values())

    def as_json(self) -> dict[str, Any]:
        """The ``criticality`` object of ``certify --criticality --json``."""
        return {
            "cue": self.cue,
            "cue_spread_cm": self.spread_cm,
            "cue_spread_deg": self.spread_deg,
            "states": self.states,
            **{name: round(self.rate(name), 4) for name in POLICIES},
            "successes": dict(self.successes),
            "checks": self.checks(),
            "passed": self.passed,
            "policies": {
                name: {"policy": p, "policy_args": a} for name, (p, a) in POLICIES.items()
            },
        }


def cue_spread(task_id: str, states: int | None = None) -> tuple[str, Any]:
    """The task's cue (as text) and its spread over its stored init states."""
    from occbench.env import OccEnv
    from occbench.scene import cue

    env = OccEnv(task_id, cameras=())
    try:
        init = env.load_init_states()[:states]
        if env.problem.critical_cue is None:
            raise CriticalityError(f"{task_id}: the sheet names no critical cue")
        poses = cue.cue_poses(env.model, env.scene.index, env.problem, init)
        return str(env.problem.critical_cue), cue.spread(poses)
    finally:
        env.close()


def object_spreads(task_id: str, states: int | None = None) -> dict[str, Any]:
    """Each object of interest's spread over the task's init states (a task with no cue,
    LIBERO's own): name -> ``Spread``; regions of the table are left out."""
    from occbench.env import OccEnv
    from occbench.scene import cue

    env = OccEnv(task_id, cameras=())
    try:
        init = env.load_init_states()[:states]
        out = {}
        for name in env.problem.obj_of_interest:
            if name in env.scene.index.table_regions:
                continue
            out[name] = cue.spread(cue.poses_at(env.model, env.scene.index, init, name))
        return out
    finally:
        env.close()


def successes_in_run(run: str | Path, task_id: str, rate: str, n: int) -> int | None:
    """Successes of rate ``rate``'s policy on the task's first ``n`` init states, read from a
    finished ``occbench score`` run folder (a whole board's run, for one); ``None`` when the
    run scored another policy or not this task.

    The run must have been scored on today's task file, model and init states, with one
    episode per init state from 0 and none lost: otherwise its numbers are not this task's.
    """
    import json

    from occbench.eval import runner
    from occbench.eval.history import changed

    run = Path(run)
    try:
        doc = json.loads((run / runner.RUN_FILE).read_text())
        settings = doc["settings"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise CriticalityError(f"{run}: not a scored run folder ({e})") from None
    policy, args = POLICIES[rate]
    if (settings.get("policy"), settings.get("policy_args") or {}) != (policy, args):
        return None
    if task_id not in (settings.get("tasks") or ()):
        return None
    stale = changed(doc, [task_id]).get(task_id)
    if stale:
        raise CriticalityError(
            f"{run}: scored {task_id} on another {', '.join(stale)} than today's; score it again"
        )
    records = {r.init_index: r for r in runner.read_records(run) if r.task == task_id}
    missing = [i for i in range(n) if i not in records]
    if missing:
        raise CriticalityError(
            f"{run}: {task_id} has no episode from init state(s) {missing[:5]} "
            f"({len(records)} scored, {n} asked for)"
        )
    lost = [records[i] for i in range(n) if records[i].error]
    if lost:
        raise CriticalityError(
            f"{run}: {task_id} lost {len(lost)} episode(s), first: {lost[0].error}"
        )
    return sum(records[i].success for i in range(n))


def _scored_rate(
    scored: tuple[str | Path, ...], task_id: str, rate: str, n: int
) -> tuple[str | Path, int] | None:
    """The first of ``scored`` that gives ``rate`` on today's task, with its successes.

    A run that scored the task on another file, model or init states (an older whole-suite
    run beside a newer one for this task) is passed over when another run gives the rate;
    when none does, its refusal is the error: scoring anew would hide that it was stale.
    """
    refused: CriticalityError | None = None
    for run in scored:
        try:
            k = successes_in_run(run, task_id, rate, n)
        except CriticalityError as e:
            refused = refused or e
            continue
        if k is not None:
            return run, k
    if refused is not None:
        raise refused
    return None


def criticality(
    task_id: str,
    *,
    states: int | None = None,
    workers: int = 1,
    runs_dir: str | Path | None = None,
    progress: bool = False,
    scored: tuple[str | Path, ...] = (),
) -> Criticality:
    """Measure one task: the cue's spread, then the three policies through the runner.

    ``runs_dir``: keep the three run folders there (``<runs_dir>/<stem>/<rate>``);
    without it they go to a temporary folder that is removed afterwards.
    ``scored``: finished run folders (a board's expert run, the blind policies' whole-suite
    runs) whose episodes count instead of scoring anew, where one scored that rate's policy
    on this task (``successes_in_run``); the others are scored.
    """
    from occbench.eval import runner
    from occbench.eval.score import ScoreConfig, run_score

    if states is not None and states < 1:
        raise CriticalityError(f"--states must be at least 1, got {states}")
    cue_text, spread = cue_spread(task_id, states)
    n = spread.states
    crit = Criticality(task_id, cue_text, spread.cm, spread.deg, n)
    stem = task_id.replace("/", "_")
    with tempfile.TemporaryDirectory(prefix="occbench-criticality-") as tmp:
        base = Path(runs_dir) if runs_dir is not None else Path(tmp)
        for name, (policy, args) in POLICIES.items():
            found = _scored_rate(scored, task_id, name, n)
            if found is not None:
                crit.runs[name], crit.successes[name] = str(found[0]), found[1]
                continue
            out = base / stem / name
            config = ScoreConfig(
                policy, policy_args=dict(args), suite=None, tasks=(task_id,), episodes=n,
                workers=workers, out=out, resume=(out / runner.RUN_FILE).is_file(),
            )  # fmt: skip
            run_score(config, progress=progress)
            records = runner.read_records(out)
            lost = [r for r in records if r.error]
            if lost:
                raise CriticalityError(
                    f"{task_id}: {name} lost {len(lost)} episode(s), first: {lost[0].error}"
                )
            crit.successes[name] = sum(r.success for r in records)
            if runs_dir is not None:
                crit.runs[name] = str(out)
    return crit


def format_table(crits: dict[str, Criticality]) -> str:
    """One line per task: spread, the three rates, the verdict."""
    head = (f"{'task':24s} {'cue':32s} {'spread cm':>9s} {'deg':>6s} {'expert':>7s} "
            f"{'cue-blind':>9s} {'replay-blind':>12s}  verdict")  # fmt: skip
    lines = [head, "-" * len(head)]
    for task, c in crits.items():
        failed = [k for k, v in c.checks().items() if not v["ok"]]
        verdict = "critical" if c.passed else "NOT critical (" + ", ".join(failed) + ")"
        lines.append(
            f"{task[:24]:24s} {c.cue[:32]:32s} {c.spread_cm:9.1f} {c.spread_deg:6.1f} "
            f"{c.rate('expert'):7.2f} {c.rate('cue_blind'):9.2f} {c.rate('replay_blind'):12.2f}"
            f"  {verdict}"
        )
    lines.append(
        f"bounds: expert >= {EXPERT_MIN:.2f}, cue-blind <= {CUE_BLIND_MAX:.2f}, "
        f"replay-blind <= {REPLAY_BLIND_MAX:.2f} (success rates over the init states)"
    )
    return "\n".join(lines)


def record(crits: dict[str, Criticality]) -> list[str]:
    """Write each task's certificate into its look's section of ``suite.json``; the files."""
    from occbench import catalog

    written = []
    for task, c in crits.items():
        found = catalog.find_task(task)
        if found is None or not isinstance(found[0], catalog.FolderSuite):
            raise CriticalityError(f"{task}: not a task of a shipped suite; nothing to record into")
        suite, task_id = found
        doc = c.as_json()
        doc.pop("policies")
        meta = catalog.suite_meta(suite.name)
        meta.setdefault("tasks", {}).setdefault(suite.stem(task_id), {})["criticality"] = doc
        written.append(str(catalog.write_suite_meta(suite.name, meta)))
    return written
