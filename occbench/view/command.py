"""The ``occbench view TASK|DATASET`` command: its arguments and what it runs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from occbench.errors import OccbenchError
from occbench.view.page import ViewError


def is_dataset(target: str) -> bool:
    """Whether ``target`` is a dataset folder (a LeRobot ``meta/info.json``) rather than a task."""
    return (Path(target) / "meta" / "info.json").is_file()


def open_viewer(target: str, **options: Any) -> Any:
    """A ``DatasetViewer`` for a dataset folder, else a ``TaskViewer`` for a task id or file."""
    if is_dataset(target):
        from occbench.view.dataset import DatasetViewer

        options.pop("init_index", None)
        return DatasetViewer(target, **options)
    if Path(target).is_dir():
        raise ViewError(f"{target} is a folder but not a LeRobot dataset (no meta/info.json)")
    from occbench.view.task import TaskViewer

    options.pop("episode", None)
    return TaskViewer(target, **options)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The command's arguments."""
    p.add_argument("target", metavar="TASK|DATASET", help="a task id, a .bddl file or a dataset")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default: %(default)s)")
    p.add_argument("--port", type=int, default=8080, help="port (default: %(default)s)")
    p.add_argument(
        "--ring",
        default="libero",
        help="ring cameras drawn: libero, calvin or degrees like 60,120 (default: %(default)s)",
    )
    p.add_argument("--init", type=int, default=0, help="task: the init state shown first")
    p.add_argument("--episode", type=int, default=0, help="dataset: the episode shown first")
    p.add_argument(
        "--robot-look",
        choices=("simple", "mesh"),
        default="simple",
        help="the robot as its collision meshes (fast) or its visual meshes",
    )
    p.add_argument(
        "--seconds", type=float, default=None, help="stop after this long (default: at Ctrl-C)"
    )


def run(args: argparse.Namespace) -> int:
    """Serve the page until Ctrl-C (or ``--seconds``)."""
    from occbench.options import check_range
    from occbench.scene.ring import parse_ring

    try:
        check_range("--port", args.port, 1, 65535)  # viser raises out of range in its thread
        viewer = open_viewer(
            args.target,
            ring=parse_ring(args.ring),
            init_index=args.init,
            episode=args.episode,
            host=args.host,
            port=args.port,
            robot_look=args.robot_look,
        )
    except (OccbenchError, ValueError, LookupError, OSError) as exc:
        print(f"occbench view: {exc}", file=sys.stderr)
        return 2
    print(f"view: open {viewer.url} (Ctrl-C to stop)", flush=True)
    try:
        viewer.run(args.seconds)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
    return 0
