"""The ``occbench view TASK|DATASET`` command: its options (``ViewConfig``) and what it runs."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from occbench.errors import OccbenchError
from occbench.view import HOST, PORT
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


@dataclass(frozen=True)
class ViewConfig:
    """``occbench view``: what is shown, where it is served, how it starts.

    Attributes:
        target: a task id, a .bddl file or a dataset folder.
        host: address to serve on.
        port: port to serve on.
        ring: ring cameras drawn: libero, calvin or degrees like 60,120.
        init: task: the init state shown first.
        episode: dataset: the episode shown first.
        robot_look: the robot as its collision meshes (fast) or its visual meshes.
        seconds: stop after this long (default: at Ctrl-C).
    """

    target: str = field(metadata={"positional": True, "metavar": "TASK|DATASET"})
    host: str = HOST
    port: int = PORT
    ring: str = "libero"
    init: int = 0
    episode: int = 0
    robot_look: str = field(default="simple", metadata={"choices": ("simple", "mesh")})
    seconds: float | None = None


def run(config: ViewConfig) -> int:
    """Serve the page until Ctrl-C (or ``seconds``); bad input raises a ``ViewError``."""
    from occbench.options import check_range
    from occbench.scene.ring import parse_ring

    check_range("--port", config.port, 1, 65535)  # viser raises out of range in its thread
    try:
        viewer = open_viewer(
            config.target,
            ring=parse_ring(config.ring),
            init_index=config.init,
            episode=config.episode,
            host=config.host,
            port=config.port,
            robot_look=config.robot_look,
        )
    except OccbenchError:
        raise
    except (ValueError, LookupError, OSError) as exc:  # a file or model it cannot read
        raise ViewError(f"{config.target}: {exc}") from None
    print(f"view: open {viewer.url} (Ctrl-C to stop)", flush=True)
    try:
        viewer.run(config.seconds)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
    return 0
