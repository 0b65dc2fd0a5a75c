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
    from occbench.check import check_paths, format_report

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
        files = catalog.task_files(args.suite)
    except catalog.TaskNotFoundError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    rows = []
    for task_id, path in files.items():
        p = catalog.load(path)
        rows.append(
            {
                "id": task_id,
                "instruction": p.language,
                "bddl": str(path),
                "sha256": p.sha256,
                "sheet": p.sheet,
            }
        )
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            print(f"{r['id']:16s} {r['instruction']}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from occbench.demo import run_demo

    run_demo(args.out, size=args.size)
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

    p = sub.add_parser("demo", help="build and step every shipped task, write a camera sheet")
    p.add_argument("--out", default="demo_out")
    p.add_argument("--size", type=int, default=128)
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
