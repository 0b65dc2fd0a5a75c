"""``occbench replay SPLIT --format calvin``: a CALVIN split in, a LeRobot dataset with the
CALVIN camera ring out.

The replay contract is occbench's own (``occbench.replay.run``): episodes are
independent; each is replayed by a worker (this process with one worker, spawned
processes with several, or Ray actors) into a fragment under ``.<out>.parts/``; when
all are done LeRobot's ``aggregate_datasets`` joins them into ``<out>`` in episode
order, with occbench's sidecar: one record per episode (every ring frame's sha256, the
restore checks), ``meta/occbench/replay.json`` (settings, every camera's intrinsics and
extrinsics, the ring's convention, the report) and a preview. An interrupted replay
resumes from its whole fragments; an episode that cannot be replayed is reported and
left out; the split and the checkout are only read.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from occbench.calvin.bullet import bullet
from occbench.calvin.cameras import (
    CONVENTION,
    RING_CONVENTION,
    azimuth_of,
    calvin_ring,
    intrinsics,
)
from occbench.calvin.checkout import check_checkout
from occbench.calvin.errors import CalvinError
from occbench.calvin.recorded import (
    RecordedRendering,
    recorded_rendering,
    unreproducible_frames,
)
from occbench.calvin.render import MIN_PSNR
from occbench.calvin.renderer import RendererChoice, choose_renderer
from occbench.calvin.scene import SCENES, CalvinScene, load_setup
from occbench.calvin.source import CalvinSplit
from occbench.calvin.split_scene import choose_scenes, split_scenes
from occbench.calvin.worker import (
    GRIPPER,
    STATIC,
    CalvinJob,
    CalvinWorker,
    output_features,
)
from occbench.dataset import sidecar
from occbench.dataset.format import repo_id
from occbench.replay.fragment import (
    PREVIEW_FILE,
    RECORD_FILE,
    assemble,
    fragment_dir,
    read_fragment_record,
)
from occbench.replay.run import (
    REPLAY_FILE,
    SETTINGS_FILE,
    ReplaySummary,
    dispatch,
    parts_dir,
    run_fragments,
)

BACKENDS = ("local", "ray")
AUTO = "auto"
FPS = 30
"""CALVIN's control rate (``control_freq``), the rate its splits are recorded at."""
FORMAT = "calvin"


@dataclass(frozen=True)
class CalvinReplayConfig:
    """One CALVIN replay.

    Attributes:
        source: the CALVIN split folder (``.../task_D_D/training``).
        out: the new dataset's folder (must not exist).
        calvin_env: the user's ``calvin_env`` checkout (URDFs and configs are read from it).
        scene: ``auto``: the split's scene, from its ``scene_info.npy`` (each episode's, so
            mixed splits such as ABC->D's work) or its ``.hydra/`` config; or ``A`` .. ``D``,
            refused where the split says otherwise, needed where it says nothing.
        cameras: ``ring`` (every camera of ``ring``) and/or ring camera names.
        ring: ``calvin`` (30/216/288 + overhead), ``libero`` or azimuths in degrees.
        size: image size of the ring cameras (None: the recorded static camera's).
        renderer: ``auto`` (EGL where PyBullet's plugin loads, TinyRenderer otherwise),
            ``egl`` or ``tiny``.
        workers: episodes replayed at once.
        backend: ``local`` or ``ray``.
        ray_address: an existing Ray cluster (None: ``RAY_ADDRESS`` or a local one).
        verify: fail an episode whose restored state is off the record by more than 1e-5,
            or whose re-rendered static image is under ``MIN_PSNR`` (30 dB) from the
            recorded one on a frame a restore can reproduce (``occbench.calvin.recorded``
            names the others: their PSNR is recorded, not held to the floor).
        resume: finish an interrupted replay into the same ``out``.
        encoder_threads: threads per video encoder (None: 1 with several workers).
    """

    source: Path
    out: Path
    calvin_env: Path
    scene: str = AUTO
    cameras: tuple[str, ...] = ("ring",)
    ring: str | tuple[float, ...] = "calvin"
    size: int | None = None
    renderer: str = "auto"
    workers: int = 1
    backend: str = "local"
    ray_address: str | None = None
    verify: bool = False
    resume: bool = False
    encoder_threads: int | None = None

    def settings(self, renderer: str) -> dict[str, Any]:
        """The settings the output depends on (a resume must repeat them)."""
        d = asdict(self)
        for key in ("out", "workers", "backend", "ray_address", "resume", "encoder_threads"):
            d.pop(key)
        d["source"] = str(Path(self.source).resolve())
        d["calvin_env"] = str(Path(self.calvin_env).resolve())
        d["renderer"] = renderer
        d["format"] = FORMAT
        return json.loads(json.dumps(d))


def resolve_renderer(requested: str) -> str:
    """``egl`` or ``tiny``: what ``auto`` gives on this machine (EGL where it loads)."""
    return choose_renderer(requested).name


def scene_labels(setups: list) -> list[str]:
    """``scene_obs`` names: the scene's own, or, when the scenes order their blocks
    differently (A: pink, blue, red; D: red, blue, pink), ``block_<k>_x`` .. by position."""
    names = [s.scene_obs_labels() for s in setups]
    if all(n == names[0] for n in names):
        return names[0]
    n = len(names[0]) - 6 * len(setups[0].movable_objects)
    return names[0][:n] + [
        f"block_{k}_{ax}"
        for k in range(len(setups[0].movable_objects))
        for ax in ("x", "y", "z", "rx", "ry", "rz")
    ]


def plan_cameras(config: CalvinReplayConfig, static_size: tuple[int, int], setup: Any) -> tuple:
    """The ring cameras the replay renders, at their size, in output order."""
    size = config.size or static_size[0]
    ring = calvin_ring(setup.static_camera, setup.robot_base, config.ring, size)
    by_name = {c.name: c for c in ring}
    wanted: list[str] = []
    for name in config.cameras:
        wanted.extend(by_name if name == "ring" else [name])
    unknown = [c for c in wanted if c not in by_name and c not in (STATIC, GRIPPER)]
    if unknown:
        raise CalvinError(
            f"unknown cameras {unknown}: name ring or a camera of the ring ({', '.join(by_name)})"
        )
    return tuple(by_name[c] for c in dict.fromkeys(wanted) if c in by_name)


def _prepare(config: CalvinReplayConfig, settings: dict[str, Any]) -> Path:
    out, parts = Path(config.out), parts_dir(Path(config.out))
    src = Path(config.source).resolve()
    if out.resolve() == src or src in out.resolve().parents:
        raise CalvinError("--out is inside the CALVIN split: a replay never writes into its input")
    if out.exists():
        raise CalvinError(f"{out} already exists; choose another --out")
    path = parts / SETTINGS_FILE
    if parts.exists():
        if not config.resume:
            whole = len(list(parts.glob(f"*/{RECORD_FILE}")))
            raise CalvinError(
                f"an interrupted replay into {out} is at {parts} (it holds {whole} whole "
                "episodes): pass --resume to finish it, or delete that folder"
            )
        if path.is_file() and json.loads(path.read_text()) != settings:
            raise CalvinError(f"--resume with other settings than the replay at {parts}")
    elif config.resume:
        raise CalvinError(f"--resume: no interrupted replay into {out} ({parts} does not exist)")
    parts.mkdir(parents=True, exist_ok=True)
    sidecar.write_atomic(path, json.dumps(settings, indent=2) + "\n")
    return parts


def replay_calvin(
    config: CalvinReplayConfig,
    progress: bool = True,
    say: Callable[[str], None] | None = None,
) -> ReplaySummary:
    """Replay every episode of the CALVIN split ``config.source`` into ``config.out``.

    ``say`` is given, once, the line that names the renderer (and a fallback to
    TinyRenderer, where ``auto`` did not get EGL).
    """
    if config.backend not in BACKENDS:
        raise CalvinError(f"--backend must be one of {', '.join(BACKENDS)}, got {config.backend!r}")
    if config.scene not in (*SCENES, AUTO):
        raise CalvinError(
            f"--scene must be one of {', '.join(SCENES)} or {AUTO}, got {config.scene!r}"
        )
    if config.workers < 1:
        raise CalvinError(f"--workers must be at least 1, got {config.workers}")
    try:
        bullet()
    except ImportError:
        raise CalvinError(
            "--format calvin needs PyBullet: pip install 'occbench[calvin]'"
        ) from None
    split = CalvinSplit(config.source)
    said = split_scenes(split, Path(config.calvin_env), SCENES)
    used = choose_scenes(said, config.scene, split.root)
    setups = {s: load_setup(config.calvin_env, s) for s in used}
    for s in setups.values():
        check_checkout(s)
    setup = setups[used[0]]
    cameras = plan_cameras(config, split.static_size, setup)
    for name, s in setups.items():
        n_scene = len(s.scene_obs_labels())
        if len(split.first.scene_obs) != n_scene:
            raise CalvinError(
                f"{split.root}: scene_obs has {len(split.first.scene_obs)} values, scene "
                f"{name} has {n_scene}: is it the split's scene?"
            )
    labels = scene_labels(list(setups.values()))
    choice = choose_renderer(config.renderer)
    renderer = choice.name
    recorded = recorded_rendering(split.root)
    if config.verify and recorded.renderer not in (None, renderer):
        raise CalvinError(
            f"--verify: {recorded.where} says the split was rendered with {recorded.renderer}, "
            f"this replay renders with {renderer} (their images are about 20 dB apart): "
            f"pass --renderer {recorded.renderer}"
        )
    settings = config.settings(renderer)
    if say is not None:
        say(choice.line())
    parts = _prepare(config, settings)
    features = output_features(split, setup.robot_obs_labels(), labels, cameras)
    threads = config.encoder_threads or (1 if config.workers > 1 else None)
    job = CalvinJob(
        str(split.root),
        str(config.calvin_env),
        config.scene if config.scene != AUTO or said.per_episode else used[0],
        str(parts),
        cameras,
        renderer,
        features,
        FPS,
        config.verify,
        threads,
        unreproducible_frames(split.ids, recorded) if config.verify else {},
    )
    rows = list(range(len(split)))
    started = time.perf_counter()

    def results_of(todo: list[int]) -> Iterator[dict[str, Any]]:
        worker = (CalvinWorker, (job,))
        return dispatch(
            worker, todo, config.workers, config.backend, config.ray_address, CalvinError
        )

    try:
        ordered, whole, replay_s = run_fragments(parts, rows, results_of, "calvin replay", progress)
    except CalvinError:  # refused before any episode was rendered (a Ray cluster not found)
        if not list(parts.glob(f"*/{RECORD_FILE}")):
            shutil.rmtree(parts, ignore_errors=True)
        raise
    if not whole:
        # every episode ran and failed: not an interrupted replay, so nothing is kept to resume
        shutil.rmtree(parts, ignore_errors=True)
        return ReplaySummary(None, ordered, replay_s)
    _finish(config, setup, settings, choice, recorded, parts, whole, cameras, ordered)
    return ReplaySummary(
        Path(config.out), ordered, replay_s, time.perf_counter() - started - replay_s
    )


def _checkout_version(root: Path) -> str | None:
    snap = root / "SNAPSHOT"
    if snap.is_file():
        return snap.read_text().split()[0]
    head = root / ".git" / "HEAD"
    return head.read_text().strip() if head.is_file() else None


def _finish(
    config: CalvinReplayConfig,
    setup: Any,
    settings: dict[str, Any],
    renderer: RendererChoice,
    recorded: RecordedRendering,
    parts: Path,
    whole: list[int],
    cameras: tuple,
    results: list[dict[str, Any]],
) -> None:
    """Join the fragments, write the sidecar, move the dataset into place, drop the parts."""
    from occbench import versions

    out = Path(config.out)
    staging = out.with_name(f".{out.name}.assembling")
    fragments = [fragment_dir(parts, r) for r in whole]
    assemble(fragments, staging, repo_id(out))
    for new_index, folder in enumerate(fragments):
        record = read_fragment_record(folder)
        assert record is not None
        record["episode_index"] = new_index
        sidecar.write_episode(staging, record)
    static = setup.static_camera
    described = {STATIC: static.describe()}
    gripper = setup.cameras.get(GRIPPER)
    if gripper is not None:
        described[GRIPPER] = {
            "name": GRIPPER,
            "fov": float(gripper["fov"]),
            "width": int(gripper["width"]),
            "height": int(gripper["height"]),
            "intrinsics": intrinsics(
                float(gripper["fov"]), int(gripper["width"]), int(gripper["height"])
            ).tolist(),
            "extrinsics": None,
            "mounted_on": "gripper_cam",
            "convention": CONVENTION,
        }
    described.update({c.name: c.describe() for c in cameras})
    info = {
        "format": FORMAT,
        "settings": settings,
        "renderer": renderer.as_json(),
        "recorded_rendering": {
            "renderer": recorded.renderer,
            "processes": recorded.processes,
            "config": None if recorded.where is None else str(recorded.where),
            "min_psnr": MIN_PSNR,
        },
        "created_with": versions.manifest(),
        "calvin_env": {
            "path": str(Path(config.calvin_env).resolve()),
            "version": _checkout_version(Path(config.calvin_env)),
            "robot": setup.robot_name,
        },
        "ring": {
            "preset": config.ring if isinstance(config.ring, str) else list(config.ring),
            "convention": RING_CONVENTION,
            "static_camera_azimuth": azimuth_of(static, setup.robot_base, static.look_from),
        },
        "cameras": described,
        "episodes": results,
    }
    sidecar.write_atomic(staging / sidecar.SIDECAR / REPLAY_FILE, json.dumps(info, indent=2) + "\n")
    preview = fragments[0] / PREVIEW_FILE
    if preview.is_file():
        shutil.copyfile(preview, staging / sidecar.SIDECAR / PREVIEW_FILE)
    staging.rename(out)
    shutil.rmtree(parts, ignore_errors=True)


__all__ = ["CalvinReplayConfig", "CalvinScene", "replay_calvin", "resolve_renderer"]
