"""The ``occbench`` command: thin shells over library functions.

Exit codes: 0 ok, 2 bad input (one line per error on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence

EXIT_BAD_INPUT = 2


def _check(args: argparse.Namespace) -> int:
    from occbench.suite.check import check_paths, format_report

    reports = check_paths(args.targets, parse_only=args.parse_only)
    if args.json:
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
        if r.ok and not args.json:
            print(format_report(r))
    return 0 if all(r.ok for r in reports) else EXIT_BAD_INPUT


def _tasks(args: argparse.Namespace) -> int:
    from occbench import catalog

    try:
        infos = [catalog.task_info(t) for t in catalog.task_files(args.suite)]
    except catalog.TaskNotFoundError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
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


def _task_ids(args: argparse.Namespace) -> list[str]:
    from occbench import catalog

    if args.tasks:
        return [t.strip() for t in args.tasks.split(",") if t.strip()]
    return list(catalog.task_files(args.suite))


def _init_states(args: argparse.Namespace) -> int:
    from occbench import calibrate, catalog

    try:
        tasks = _task_ids(args)
        for task in tasks:
            print(f"{task}: wrote {calibrate.make_init_states(task, args.count)}")
    except catalog.TaskNotFoundError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.calibrate:
        for task in tasks:
            run = calibrate.calibrate_task(task)
            print(
                f"{task}: expert {run.successes}/{run.episodes}, longest {run.longest} "
                f"steps -> max_steps {run.max_steps}"
            )
    return 0


def _certify(args: argparse.Namespace) -> int:
    from occbench import catalog
    from occbench.init_states import InitStateError
    from occbench.suite.certify import CertifyError, certify, format_table

    try:
        tasks = args.tasks or list(catalog.task_files(args.suite))
        certs = certify(tasks, size=args.size, states=args.states, png_dir=args.png)
    except (catalog.TaskNotFoundError, CertifyError, InitStateError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
        print(json.dumps({"tasks": {t: c.as_json() for t, c in certs.items()}}, indent=2))
    else:
        print(format_table(certs))
        if args.png:
            print(f"contact sheets in {args.png}/")
    return 0 if all(c.passed for c in certs.values()) else 1


def _policies(args: argparse.Namespace) -> int:
    from occbench.policies import registry

    rows = [registry.describe(n) for n in sorted(registry.entry_points())]
    if args.json:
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
    from occbench import catalog
    from occbench.eval.runner import RunError
    from occbench.eval.score import score
    from occbench.init_states import InitStateError
    from occbench.policies.registry import PolicyError, parse_policy_args

    try:
        summary = score(
            args.policy,
            policy_args=parse_policy_args(args.policy_arg),
            tasks=[t for t in (args.tasks or "").split(",") if t] or None,
            suite=args.suite,
            episodes=args.episodes,
            seed=args.seed,
            workers=args.workers,
            backend=args.backend,
            out=args.out,
            video=args.video,
            resume=args.resume,
            step_timeout=args.step_timeout,
            max_steps=args.max_steps,
            ray_address=args.ray_address,
        )
    except (PolicyError, RunError, InitStateError, catalog.TaskNotFoundError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    from occbench.eval.summary import table_rows

    print(table_rows([summary], list(summary["tasks"])), end="")
    print(f"wrote {args.out}/: episodes.jsonl summary.json table.md success.png")
    return 0


def _leaderboard(args: argparse.Namespace) -> int:
    from pathlib import Path

    from occbench import leaderboard

    root = Path(args.root) if args.root else None
    try:
        if args.action == "add":
            if not args.run_dir:
                print("occbench leaderboard add needs RUN_DIR", file=sys.stderr)
                return EXIT_BAD_INPUT
            path = leaderboard.add(args.run_dir, args.name, root, args.episodes)
            print(f"added {path}")
        md, page = leaderboard.build(root)
    except leaderboard.SubmissionError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"wrote {md} and {page}")
    return 0


def _collect(args: argparse.Namespace) -> int:
    from pathlib import Path

    from occbench._logging import quiet_datasets

    quiet_datasets()  # the terminal is the operator's: no progress bars

    from occbench import catalog
    from occbench.collect import CollectConfig, CollectError, collect
    from occbench.collect.registry import parse_options
    from occbench.init_states import InitStateError

    try:
        config = CollectConfig(
            task=args.task,
            out=Path(args.out),
            device=args.device,
            episodes=args.episodes,
            device_options=parse_options(args.device_arg),
            resume=args.resume,
            init=args.init,
            seed=args.seed,
            mcap=None if args.mcap is None else Path(args.mcap or Path(args.out) / "raw"),
            view=args.view,
            view_port=args.view_port,
            realtime=args.realtime,
            max_steps=args.max_steps,
            image_size=args.image_size,
            max_attempts=args.max_attempts,
        )
        from occbench._logging import quiet_libav

        quiet_libav()
        summary = collect(config)
    except (CollectError, InitStateError, catalog.TaskNotFoundError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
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
        return 130
    return 0


def _replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from occbench._logging import quiet_datasets

    quiet_datasets()
    from occbench._logging import quiet_libav
    from occbench.replay import ReplayConfig, ReplayError, replay
    from occbench.replay.report import format_report
    from occbench.scene.cameras import CameraError
    from occbench.scene.ring import parse_ring

    quiet_libav()
    try:
        config = ReplayConfig(
            source=Path(args.dataset),
            out=Path(args.out),
            cameras=tuple(c for c in args.cameras.split(",") if c),
            ring=parse_ring(args.ring),
            size=args.size,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
            verify=args.verify,
            visibility=args.visibility,
            resume=args.resume,
        )
        summary = replay(config)
    except (ReplayError, CameraError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    print(format_report(summary, verbose=args.verify))
    return 1 if summary.failed else 0


def _train(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    from occbench._logging import quiet_datasets

    quiet_datasets()
    from occbench.policies.univiewvla.errors import UniviewVLAError
    from occbench.policies.univiewvla.train import TrainConfig, train

    try:
        config = TrainConfig(
            policy=args.policy,
            datasets=tuple(Path(d) for d in args.dataset),
            stage=args.stage,
            size=args.config,
            out=Path(args.out),
            init=Path(args.init) if args.init else None,
            steps=args.steps,
            batch_size=args.batch_size,
            lr=args.lr,
            device=args.device,
            side_view=args.side_view,
            seed=args.seed,
            threads=args.threads,
            codes_cache=Path(args.codes_cache) if args.codes_cache else None,
        )
        result = train(config)
    except UniviewVLAError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    if int(os.environ.get("RANK", "0")) == 0:
        print(
            f"{args.policy} {args.stage}: {len(result.losses)} steps in {result.seconds:.0f} s "
            f"({result.steps_per_s:.2f} steps/s), loss {result.losses[0]:.3f} -> "
            f"{sum(result.losses[-10:]) / len(result.losses[-10:]):.3f}; wrote {result.out}"
        )
    return 0


def _demo(args: argparse.Namespace) -> int:
    from occbench.demo import run_demo, run_score_demo

    run_demo(args.out, size=args.size)
    run_score_demo(args.out, episodes=args.episodes, workers=args.workers)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(prog="occbench", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("check", help="parse, build and step task files")
    p.add_argument("targets", nargs="+", metavar="FILE_OR_TASK_ID")
    p.add_argument("--parse-only", action="store_true", help="only parse, do not build")
    p.add_argument("--json", action="store_true", help="print the reports as JSON")
    p.set_defaults(func=_check)

    p = sub.add_parser("tasks", help="list the shipped tasks")
    p.add_argument("--suite", default=None)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_tasks)

    p = sub.add_parser("init-states", help="(re)make the fixed init states of tasks")
    p.add_argument("--suite", default=None)
    p.add_argument("--tasks", default=None, help="comma-separated task ids")
    p.add_argument("--count", type=int, default=50)
    p.add_argument(
        "--calibrate",
        action="store_true",
        help="also run the scripted expert and write max steps into the suite",
    )
    p.set_defaults(func=_init_states)

    p = sub.add_parser("certify", help="measure how hidden each task's critical object is")
    p.add_argument("tasks", nargs="*", metavar="TASK")
    p.add_argument("--suite", default=None)
    p.add_argument("--size", type=int, default=128, help="image size of the measurement")
    p.add_argument("--states", type=int, default=None, help="only the first N init states")
    p.add_argument("--json", action="store_true")
    p.add_argument("--png", default=None, metavar="DIR", help="write a contact sheet per task")
    p.set_defaults(func=_certify)

    p = sub.add_parser("policies", help="list the installed policies and what they need")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_policies)

    p = sub.add_parser("score", help="score a policy on tasks under the fixed protocol")
    p.add_argument("--policy", required=True, help="a policy name or package.module:Class")
    p.add_argument("--policy-arg", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--suite", default="occlusion")
    p.add_argument("--tasks", default=None, help="comma-separated task ids (instead of --suite)")
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", default=None, help="an existing Ray cluster (default: local)")
    p.add_argument("--out", default="runs/score")
    p.add_argument("--video", action="store_true", help="an mp4 per episode (agentview | wrist)")
    p.add_argument("--resume", action="store_true", help="finish the run in --out")
    p.add_argument("--step-timeout", type=float, default=60.0)
    p.add_argument("--max-steps", type=int, default=None, help="override every task's max steps")
    p.set_defaults(func=_score)

    p = sub.add_parser("leaderboard", help="add a validated run; build the leaderboard pages")
    p.add_argument("action", choices=("add", "build"))
    p.add_argument("run_dir", nargs="?", default=None)
    p.add_argument("--name", default=None, help="row label (default: the policy name)")
    p.add_argument(
        "--root", default=None, help="another board's folder (default: the official leaderboard/)"
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="episodes per task of a new board under --root (the official board's is 50)",
    )
    p.set_defaults(func=_leaderboard)

    p = sub.add_parser("collect", help="record teleoperated demonstrations into a LeRobot dataset")
    p.add_argument("--task", required=True, help="a task id or .bddl path")
    p.add_argument(
        "--device", default="keyboard", help="spacemouse, keyboard, web, scripted or module:Class"
    )
    p.add_argument("--device-arg", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--episodes", type=int, default=1, help="episodes to keep")
    p.add_argument("--out", required=True, metavar="DATASET_DIR")
    p.add_argument("--resume", action="store_true", help="add episodes to the dataset in --out")
    p.add_argument(
        "--mcap",
        nargs="?",
        const="",
        default=None,
        metavar="PATH",
        help="write the session's raw MCAP log (default: DATASET_DIR/raw/session-<time>.mcap)",
    )
    p.add_argument(
        "--init",
        choices=("fixed", "sampled"),
        default="fixed",
        help="the task's stored init states in turn, or freshly sampled ones",
    )
    p.add_argument("--seed", type=int, default=0, help="first seed with --init sampled")
    p.add_argument(
        "--view",
        choices=("auto", "viser", "window", "terminal", "none"),
        default="auto",
        help="live view (auto: the web page, a window, or a line)",
    )
    p.add_argument("--view-port", type=int, default=8080, help="port of a viser live view")
    p.add_argument(
        "--realtime",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="hold the loop to 20 Hz (default: yes for people, no for scripted)",
    )
    p.add_argument("--max-steps", type=int, default=None, help="steps before an episode times out")
    p.add_argument("--image-size", type=int, default=128)
    p.add_argument(
        "--max-attempts",
        type=int,
        default=None,
        help="episodes to try before giving up (default: no limit for people, "
        "3 per wanted episode for scripted)",
    )
    p.set_defaults(func=_collect)

    p = sub.add_parser(
        "replay", help="re-render a demonstration dataset from a ring of extra cameras"
    )
    p.add_argument("dataset", metavar="DATASET_DIR")
    p.add_argument("--out", required=True, metavar="NEW_DATASET_DIR")
    p.add_argument(
        "--cameras",
        default="ring",
        help="cameras to add: ring (all of --ring) and/or names such as ring_060,overhead",
    )
    p.add_argument("--ring", default="libero", help="libero, calvin or degrees like 30,150,270")
    p.add_argument("--size", type=int, default=None, help="image size of the added cameras")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", default=None, help="an existing Ray cluster (--backend ray)")
    p.add_argument(
        "--verify",
        action="store_true",
        help="fail episodes whose recorded images or success do not reproduce bit for bit",
    )
    p.add_argument(
        "--visibility",
        action="store_true",
        help="add observation.visibility.<camera>: the critical object's visible fraction",
    )
    p.add_argument("--resume", action="store_true", help="finish an interrupted replay")
    p.set_defaults(func=_replay)

    p = sub.add_parser("train", help="train UniviewVLA or a baseline, one stage at a time")
    p.add_argument("--policy", required=True, choices=("univiewvla", "two_camera", "three_camera"))
    p.add_argument(
        "--dataset", action="append", required=True, help="a ring-replayed dataset (repeatable)"
    )
    p.add_argument("--stage", required=True, choices=("tokenizer", "world", "action"))
    p.add_argument("--config", default="tiny", choices=("tiny", "base"))
    p.add_argument("--out", required=True, metavar="CKPT_DIR")
    p.add_argument("--init", default=None, help="checkpoint to start from (default: --out)")
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--batch-size", type=int, default=4)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--side-view", default="ring_120", help="three_camera's physical ring camera")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: default)")
    p.add_argument(
        "--codes-cache", default=None, help="keep every frame's VQ codes here for later stages"
    )
    p.set_defaults(func=_train)

    from occbench.view import command as view_command

    p = sub.add_parser("view", help="a task or a dataset's episodes in 3D, in a browser (viser)")
    view_command.add_arguments(p)
    p.set_defaults(func=view_command.run)

    p = sub.add_parser("demo", help="build and step every shipped task, write a camera sheet")
    p.add_argument("--out", default="demo_out")
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--episodes", type=int, default=2, help="episodes per task of the score run")
    p.add_argument("--workers", type=int, default=2)
    p.set_defaults(func=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``occbench`` command."""
    args = build_parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except BrokenPipeError:  # `occbench tasks | head`: the reader left, nothing is wrong
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
