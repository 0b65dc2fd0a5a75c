"""``occbench replay ... --format calvin``: the options CALVIN adds to ``replay``, and its command.

``occbench.cli`` adds these options to its ``replay`` parser and hands a parsed
namespace with ``--format calvin`` to ``command``; the replay's own options
(``--out``, ``--cameras``, ``--ring``, ``--size``, ``--workers``, ``--backend``,
``--ray-address``, ``--verify``, ``--resume``) keep their meaning, except that
``--ring`` means ``calvin`` for CALVIN splits when it is left at ``replay``'s default
(``libero``; give the LIBERO angles as degrees, ``--ring 60,120,240,300``, to use them).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

from occbench.calvin import RENDERERS, SCENES
from occbench.calvin.errors import CalvinError

FORMATS = ("occbench", "calvin")


@dataclass(frozen=True)
class CalvinOptions:
    """The options CALVIN adds to ``occbench replay``.

    Attributes:
        format: the input: an occbench dataset, or a CALVIN split (episode_XXXXXXX.npz
            frames).
        calvin_env: your calvin_env checkout.
        scene: the split's CALVIN scene; auto: each episode's, from the split's
            scene_info.npy.
        renderer: PyBullet renderer: EGL where its plugin loads (auto), egl or tiny (CPU).
    """

    format: str = field(default="occbench", metadata={"choices": FORMATS})
    calvin_env: Path | None = field(default=None, metadata={"metavar": "PATH"})
    scene: str = field(default="auto", metadata={"choices": (*SCENES, "auto")})
    renderer: str = field(default="auto", metadata={"choices": RENDERERS})


def add_options(parser: argparse.ArgumentParser) -> None:
    """``CalvinOptions`` (``--format``, ``--calvin-env``, ``--scene``, ``--renderer``) on
    ``replay``, in a group of their own."""
    from occbench import options

    group = parser.add_argument_group("CALVIN splits (--format calvin; needs occbench[calvin])")
    options.add_options(group, CalvinOptions)  # type: ignore[arg-type]


def _replay_default_ring() -> object:
    import dataclasses

    from occbench.replay.run import ReplayConfig

    return next(f.default for f in dataclasses.fields(ReplayConfig) if f.name == "ring")


def config_from(args: argparse.Namespace):  # noqa: ANN201  (CalvinReplayConfig, imported late)
    """The ``CalvinReplayConfig`` of a parsed ``replay --format calvin`` command line."""
    from occbench.calvin.run import CalvinReplayConfig
    from occbench.scene.cameras import CameraError
    from occbench.scene.ring import parse_ring

    if args.calvin_env is None:
        raise CalvinError("--format calvin needs --calvin-env PATH (your calvin_env checkout)")
    if getattr(args, "visibility", False):
        raise CalvinError("--visibility is not available with --format calvin")
    source = getattr(args, "source", None) or getattr(args, "dataset", None)
    cameras = args.cameras if isinstance(args.cameras, (list, tuple)) else str(args.cameras)
    if isinstance(cameras, str):
        cameras = [c for c in cameras.split(",") if c]
    try:
        ring = args.ring if isinstance(args.ring, tuple) else parse_ring(str(args.ring))
        if ring == _replay_default_ring():
            ring = "calvin"
    except CameraError as exc:
        raise CalvinError(str(exc)) from None
    return CalvinReplayConfig(
        source=Path(source),
        out=Path(args.out),
        calvin_env=Path(args.calvin_env),
        scene=args.scene,
        cameras=tuple(cameras),
        ring=ring,
        size=args.size,
        renderer=args.renderer,
        workers=args.workers,
        backend=args.backend,
        ray_address=args.ray_address,
        verify=args.verify,
        resume=args.resume,
    )


def command(args: argparse.Namespace) -> int:
    """Run the replay: 0 when every episode was written, 1 when some were left out; bad
    input raises a ``CalvinError`` (``occbench.cli.main``: one line, exit 2)."""
    from occbench._logging import quiet_datasets, quiet_libav

    quiet_datasets()
    quiet_libav()
    from occbench.calvin.run import replay_calvin
    from occbench.replay.report import format_report

    summary = replay_calvin(config_from(args), say=lambda line: print(line, flush=True))
    print(format_report(summary, verbose=args.verify))
    for r in summary.results:
        for f in r.get("unreproducible", []):
            psnr = f["psnr"] if isinstance(f["psnr"], str) else f"{f['psnr']:.1f}"
            print(f"episode {r['episode']}, frame {f['frame']}: {psnr} dB, not held: {f['why']}")
    return 1 if summary.failed else 0
