"""The ``occbench`` command: thin shells over library functions.

Exit codes: 0 ok, 2 bad input (one line per error on stderr, no traceback). Every
error occbench reports derives from ``occbench.errors.OccbenchError`` and is caught
once, in ``main``. Every command's options are made from its config dataclass
(``occbench.options``), so each default is declared once and ``--help`` shows it.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any

from occbench.errors import EXIT_BAD_INPUT, OccbenchError
from occbench.options import DefaultsFormatter, add_options, from_options

EXIT_INTERRUPTED = 130
"""Exit status of a command stopped by Ctrl-C or SIGTERM (what it wrote is kept)."""


def _check(args: argparse.Namespace) -> int:
    from occbench.suite.check import CheckConfig, check_paths, format_report

    config = from_options(CheckConfig, args)
    reports = check_paths(list(config.targets), parse_only=config.parse_only)
    if config.json:
        print(
            json.dumps(
                [
                    {"target": r.target, "ok": r.ok, "errors": r.errors, **r.summary}
                    for r in reports
                ],
                indent=2,
                default=str,
            )
        )
    for r in reports:
        for line in r.errors:
            print(line, file=sys.stderr)
        if r.ok and not config.json:
            print(format_report(r))
    return 0 if all(r.ok for r in reports) else EXIT_BAD_INPUT


def _tasks(args: argparse.Namespace) -> int:
    from occbench import catalog

    config = from_options(catalog.TasksConfig, args)
    infos = [catalog.task_info(t) for t in catalog.task_files(config.suite)]
    if config.json:
        print(json.dumps([i.as_json() for i in infos], indent=2))
        return 0
    for i in infos:
        print(f"{i.id}  [{i.suite}]  {i.problem.language}")
        print(
            f"  file {i.bddl}  sha256 {i.problem.sha256[:16]}  "
            f"max_steps {i.max_steps}  init_states {i.init_states}"
        )
        for line in i.problem.sheet.splitlines():
            print(f"  | {line}")
    return 0


def _init_states(args: argparse.Namespace) -> int:
    from occbench import catalog
    from occbench.init_states import MAX_COUNT
    from occbench.options import check_range, check_unique
    from occbench.suite import calibrate

    config = from_options(calibrate.InitStatesConfig, args)
    check_range("--count", config.count, 1, MAX_COUNT)
    tasks = list(config.tasks) or list(catalog.task_files(config.suite))
    for task in tasks:  # every task known before the first file is written
        catalog.resolve(task)
    check_unique("--tasks", [catalog.canonical_id(t) for t in tasks])
    for task in tasks if config.calibrate else ():
        calibrate.check_calibratable(task)
    for task in tasks:
        print(f"{task}: wrote {calibrate.make_init_states(task, config.count)}")
    if config.calibrate:
        for task in tasks:
            run = calibrate.calibrate_task(task)
            print(
                f"{task}: expert {run.successes}/{run.episodes}, longest {run.longest} "
                f"steps -> max_steps {run.max_steps}"
            )
    return 0


def _certify(args: argparse.Namespace) -> int:
    from pathlib import Path

    from occbench import catalog
    from occbench.build import TaskBuildError
    from occbench.options import check_out
    from occbench.suite import certify as cf
    from occbench.suite.certify import certify, format_table

    config = from_options(cf.CertifyConfig, args)
    if config.png is not None:  # refused before the minutes of rendering, not after
        check_out("--png", Path(config.png), resume=False)
    tasks = list(config.tasks) or list(catalog.task_files(config.suite))
    if config.visible:
        return _certify_visible(tasks, config)
    plain = [t for t in tasks if not cf.has_cue(t)]  # LIBERO's files: objects of interest
    reports, unbuilt = {}, []
    for t in plain:  # a file that cannot be built is one line; the others are measured
        try:
            reports[t] = cf.certify_objects(t, size=config.size, states=config.states)
        except TaskBuildError as exc:
            unbuilt.append(str(exc))
    for line in unbuilt:
        print(line, file=sys.stderr)
    tasks = [t for t in tasks if t not in plain]
    objects = {t: r.as_json() for t, r in reports.items()}
    if not tasks:
        if reports:
            print(json.dumps({"objects": objects}, indent=2) if config.json else
                  cf.format_objects_table(reports))  # fmt: skip
        return EXIT_BAD_INPUT if unbuilt else 0
    if reports and not config.json:
        print(cf.format_objects_table(reports))
    only = config.criticality_only
    certs = {} if only else certify(
        tasks, size=config.size, states=config.states, every=config.every, png_dir=config.png
    )  # fmt: skip
    crits = {}
    if config.criticality or only:
        from occbench.suite import criticality as cr

        crits = {
            t: cr.criticality(
                t, states=config.states, workers=config.workers, runs_dir=config.runs,
                progress=not config.json, scored=tuple(config.scored),
            )
            for t in tasks
        }  # fmt: skip
    if config.record:
        from occbench.suite.views import record

        for path in sorted(set(record(certs))):
            print(f"best fixed views written to {path}", file=sys.stderr)
        if crits:
            for path in sorted(set(cr.record(crits))):
                print(f"criticality written to {path}", file=sys.stderr)
    if config.json:
        doc = {"tasks": {t: c.as_json() for t, c in certs.items()}}
        for t, c in crits.items():
            doc["tasks"].setdefault(t, {})["criticality"] = c.as_json()
        print(json.dumps({**doc, **({"objects": objects} if reports else {})}, indent=2))
    else:
        if certs:
            print(format_table(certs))
        if crits:
            print("\n" if certs else "", end="")
            print(cr.format_table(crits))
        if config.png and certs:
            print(f"contact sheets and visibility curves in {config.png}/")
    passed = all(c.passed for c in certs.values()) and all(c.passed for c in crits.values())
    if unbuilt:
        return EXIT_BAD_INPUT
    return 0 if passed else 1


def _certify_visible(tasks: list[str], config: Any) -> int:
    """``certify --visible``: the agent view sees the cue (an unoccluded twin's check)."""
    from occbench.suite import twins

    checks = {
        t: twins.visible_check(
            t,
            states=twins.STATES if config.states is None else config.states,
            size=config.size,
            every=config.every,
        )
        for t in tasks
    }
    if config.record:
        for path in sorted({twins.record(c) for c in checks.values()}):
            print(f"agent-view visibility written to {path}", file=sys.stderr)
    if config.json:
        print(json.dumps({"visible": {t: c.as_json() for t, c in checks.items()}}, indent=2))
    else:
        print(twins.format_table(checks))
    return 0 if all(c.passed for c in checks.values()) else 1


def _policies(args: argparse.Namespace) -> int:
    from occbench.policies import registry

    config = from_options(registry.PoliciesConfig, args)
    rows = [registry.describe(n) for n in sorted(registry.entry_points())]
    if config.json:
        print(json.dumps(rows, indent=2))
        return 0
    for r in rows:
        needs = r["needs"] or {}
        cams = ",".join(needs.get("cameras", ())) or "no cameras"
        extra = " +privileged" if needs.get("privileged") else ""
        opts = " ".join(f"{k}={v}" for k, v in r["options"].items())
        print(f"{r['name']:10s} {cams}{extra}  {r['doc']}")
        if opts:
            print(f"{'':10s} options: {opts}")
    return 0


def _score(args: argparse.Namespace) -> int:
    from occbench.eval.score import ScoreConfig, run_score
    from occbench.eval.summary import table_rows

    config = from_options(ScoreConfig, args)
    try:
        summary = run_score(config)
    except KeyboardInterrupt:
        from occbench.eval.runner import read_records

        done = len(read_records(config.out))
        print(
            f"interrupted: {done} episodes are recorded in {config.out}; "
            "continue with --resume"
        )
        return EXIT_INTERRUPTED
    print(table_rows([summary], list(summary["tasks"])), end="")
    print(f"wrote {config.out}/: episodes.jsonl summary.json table.md success.png")
    errors = error_report(config.out)
    if errors:
        print(errors, file=sys.stderr)
    total = sum(t["episodes"] for t in summary["tasks"].values())
    failed = sum(t["errors"] for t in summary["tasks"].values())
    return 1 if total and failed == total else 0


def error_report(out: object, most: int = 3) -> str:
    """How many episodes of a run ended in errors, and their first distinct reasons."""
    from occbench.eval.runner import read_records

    errors = [r for r in read_records(out) if r.error]  # type: ignore[arg-type]
    if not errors:
        return ""
    reasons: list[str] = []
    for r in errors:
        if r.error not in reasons:
            reasons.append(r.error)
    lines = [f"{len(errors)} episodes ended in errors (counted as failures):"]
    for why in reasons[:most]:
        n = sum(r.error == why for r in errors)
        lines.append(f"  {n} x {why}")
    if len(reasons) > most:
        lines.append(f"  ... and {len(reasons) - most} other reasons (see episodes.jsonl)")
    return "\n".join(lines)


def _leaderboard_add(args: argparse.Namespace) -> int:
    from occbench.eval import leaderboard

    config = from_options(leaderboard.AddConfig, args)
    path = leaderboard.add(
        config.run_dir, config.name, config.root, config.episodes, config.replace
    )
    print(f"added {path}")
    md, page = leaderboard.build(config.root or path.parent.parent)  # the board of the run's look
    print(f"wrote {md} and {page}")
    return 0


def _leaderboard_build(args: argparse.Namespace) -> int:
    from occbench.eval import leaderboard

    md, page = leaderboard.build(from_options(leaderboard.BuildConfig, args).root)
    print(f"wrote {md} and {page}")
    return 0


def _leaderboard_verify(args: argparse.Namespace) -> int:
    from occbench.eval import verify

    config = from_options(verify.VerifyConfig, args)
    try:
        checks, seed = verify.verify(config.run_dir, config.episodes, config.seed, config.workers)
    except KeyboardInterrupt:
        print("interrupted: verify stopped before every episode was played again; nothing "
              "was written", file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    for check in checks:
        print(check.line())
    differ = sum(not c.agrees for c in checks)
    print(f"{len(checks) - differ} of {len(checks)} episodes played again agree with "
          f"{config.run_dir}" + (f"; {differ} differ" if differ else "")
          + f" (sample seed {seed}: --seed {seed} draws them again)")  # fmt: skip
    return 1 if differ else 0


def _collect(args: argparse.Namespace) -> int:
    from pathlib import Path

    from occbench._logging import quiet_datasets, quiet_libav

    quiet_datasets()  # the terminal is the operator's: no progress bars
    from occbench.collect import CollectConfig, collect

    mcap = None if args.mcap is None else Path(args.mcap or Path(args.out) / "raw")
    config = from_options(CollectConfig, args, mcap=mcap)
    quiet_libav()
    summary = collect(config)
    if summary.recovered:
        print(f"note: {summary.recovered}")
    print(
        f"kept {summary.kept} of {summary.attempts} episodes tried ({summary.discarded} discarded, "
        f"{summary.restarted} restarted, {summary.timed_out} timed out); {summary.out} now "
        f"has {summary.total_episodes}; step p50 {summary.step_ms_p50:.1f} ms, "
        f"p99 {summary.step_ms_p99:.1f} ms"
    )
    if summary.mcap is not None:
        print(f"raw log: {summary.mcap}")
    if summary.interrupted:
        print("interrupted: the episode in progress was dropped; continue with --resume")
        return EXIT_INTERRUPTED
    return 0


def _replay(args: argparse.Namespace) -> int:
    if args.format == "calvin":
        from occbench.calvin.cli import command

        if getattr(args, "conventions", None) is not None:
            from occbench.replay.errors import ReplayError

            raise ReplayError("--conventions is for occbench datasets, not --format calvin")

        return command(args)
    from occbench._logging import quiet_datasets, quiet_libav

    quiet_datasets()
    from occbench.replay import ReplayConfig, replay
    from occbench.replay.report import format_report

    quiet_libav()
    config = from_options(ReplayConfig, args)
    try:
        summary = replay(config)
    except KeyboardInterrupt:
        print("interrupted: the episodes replayed so far are kept; continue with --resume")
        return EXIT_INTERRUPTED
    print(format_report(summary, verbose=args.verify))
    return 1 if summary.failed else 0


def _train(args: argparse.Namespace) -> int:
    import os

    from occbench._logging import quiet_datasets

    quiet_datasets()
    from occbench.policies.univiewvla.config import TrainConfig
    from occbench.policies.univiewvla.train import train

    result = train(from_options(TrainConfig, args))
    if int(os.environ.get("RANK", "0")) == 0:
        print(
            f"{args.policy} {args.stage}: {len(result.losses)} steps in {result.seconds:.0f} s "
            f"({result.steps_per_s:.2f} steps/s), loss {result.losses[0]:.3f} -> "
            f"{sum(result.losses[-10:]) / len(result.losses[-10:]):.3f}; wrote {result.out}"
        )
    return 0


def _demo(args: argparse.Namespace) -> int:
    from occbench.demo import DemoConfig, run_demo, run_score_demo

    config = from_options(DemoConfig, args)
    run_demo(config.out, size=config.size)
    run_score_demo(config.out, episodes=config.episodes, workers=config.workers)
    return 0


def _view(args: argparse.Namespace) -> int:
    from occbench.view.command import ViewConfig, run

    return run(from_options(ViewConfig, args))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(prog="occbench", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser = functools.partial(  # type: ignore[method-assign]
        sub.add_parser, formatter_class=DefaultsFormatter
    )

    from occbench import catalog
    from occbench.suite.calibrate import InitStatesConfig
    from occbench.suite.certify import CertifyConfig
    from occbench.suite.check import CheckConfig

    p = sub.add_parser("check", help="parse, build and step task files")
    add_options(p, CheckConfig)
    p.set_defaults(func=_check)

    p = sub.add_parser("tasks", help="list the shipped tasks")
    add_options(p, catalog.TasksConfig)
    p.set_defaults(func=_tasks)

    p = sub.add_parser("init-states", help="(re)make the fixed init states of tasks")
    add_options(p, InitStatesConfig)
    p.set_defaults(func=_init_states)

    p = sub.add_parser("certify", help="measure how hidden each task's critical object is")
    add_options(p, CertifyConfig)
    p.set_defaults(func=_certify)

    from occbench.policies.registry import PoliciesConfig

    p = sub.add_parser("policies", help="list the installed policies and what they need")
    add_options(p, PoliciesConfig)
    p.set_defaults(func=_policies)

    from occbench.eval.score import ScoreConfig

    p = sub.add_parser("score", help="score a policy on tasks under the fixed protocol")
    add_options(p, ScoreConfig)
    p.set_defaults(func=_score)

    from occbench.eval.leaderboard import AddConfig, BuildConfig
    from occbench.eval.verify import VerifyConfig

    p = sub.add_parser(
        "leaderboard",
        help="add a validated run; build the leaderboard pages; verify a run by re-running it",
    )
    board = p.add_subparsers(dest="action", required=True, metavar="{add,build,verify}")
    for name, cls, func, what in (
        ("add", AddConfig, _leaderboard_add, "validate a run, add it as a row, build the pages"),
        ("build", BuildConfig, _leaderboard_build, "build the Markdown board and the HTML page"),
        ("verify", VerifyConfig, _leaderboard_verify, "play a sample of a run's episodes again"),
    ):
        about = (cls.__doc__ or "").splitlines()[0].replace("``", "")
        q = board.add_parser(name, help=what, description=about, formatter_class=DefaultsFormatter)
        add_options(q, cls)
        q.set_defaults(func=func)

    from occbench.collect.session import CollectConfig

    p = sub.add_parser("collect", help="record teleoperated demonstrations into a LeRobot dataset")
    add_options(p, CollectConfig)
    p.set_defaults(func=_collect)

    from occbench.replay.run import ReplayConfig

    p = sub.add_parser(
        "replay", help="re-render a demonstration dataset from a ring of extra cameras"
    )
    add_options(p, ReplayConfig)
    from occbench.calvin.cli import add_options as add_calvin_options

    add_calvin_options(p)
    p.set_defaults(func=_replay)

    from occbench.policies.univiewvla.config import TrainConfig

    p = sub.add_parser("train", help="train UniviewVLA or a baseline, one stage at a time")
    add_options(p, TrainConfig)
    p.set_defaults(func=_train)

    from occbench.demo import DemoConfig
    from occbench.view.command import ViewConfig

    p = sub.add_parser("view", help="a task or a dataset's episodes in 3D, in a browser (viser)")
    add_options(p, ViewConfig)
    p.set_defaults(func=_view)

    p = sub.add_parser("demo", help="build and step every shipped task, write a camera sheet")
    add_options(p, DemoConfig)
    p.set_defaults(func=_demo)
    return parser


def _terminate(signum: int, frame: object) -> None:
    """SIGTERM (``timeout``, batch schedulers) ends a command the way Ctrl-C does."""
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``occbench`` command."""
    import signal
    import threading

    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        return func(args)
    except OccbenchError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # `occbench tasks | head`: the reader left, nothing is wrong
        sys.stderr.close()
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
