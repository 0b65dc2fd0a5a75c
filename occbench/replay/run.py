"""``occbench replay``: a demonstration dataset in, the same data seen from more cameras out.

Episodes are independent: each is replayed by a worker (this process with one
worker, spawned processes with several, or Ray actors), which writes the episode
as a fragment under ``.<out>.parts/``. When all are done the fragments are joined
into ``<out>`` in episode order, with occbench's sidecar: the records (with every
camera's frame hashes), the cameras' intrinsics and extrinsics, and the replay's
report. An interrupted replay resumes from its whole fragments; an episode that
cannot be replayed is reported and left out, the others are still written; the
input dataset is only ever read.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from occbench.atomic import write_atomic
from occbench.dataset import sidecar
from occbench.dataset.format import repo_id
from occbench.options import check_out, check_range
from occbench.progress import tqdm
from occbench.replay.errors import ReplayError
from occbench.replay.fragment import (
    PREVIEW_FILE,
    assemble,
    fragment_dir,
    output_features,
    read_fragment_record,
)
from occbench.replay.render import RenderPlan
from occbench.replay.source import Source
from occbench.replay.worker import Job, ReplayWorker
from occbench.scene.cameras import CameraSpec
from occbench.scene.render import MAX_IMAGE_SIZE
from occbench.scene.ring import parse_ring, ring

REPLAY_FILE = "replay.json"
SETTINGS_FILE = "settings.json"
BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class ReplayConfig:
    """One replay.

    Attributes:
        source: the demonstration dataset (written by ``occbench collect`` or a replay).
        out: the new dataset's folder (must not exist).
        cameras: cameras to add: ``ring`` (every camera of ``ring``) and/or camera names
            such as ring_060,overhead (comma-separated).
            The recorded cameras are always kept (re-rendered and checked).
        ring: the ring: ``libero``, ``calvin`` or azimuths in degrees like 30,150,270.
        size: image size of the added cameras (None: the recorded size).
        workers: episodes replayed at once.
        backend: ``local`` (processes on this machine) or ``ray``.
        ray_address: an existing Ray cluster (None: ``RAY_ADDRESS`` or a local one).
        verify: fail an episode whose recorded images or success flags do not reproduce.
        visibility: add ``observation.visibility.<camera>`` (the critical object's
            visible fraction) for every camera.
        resume: finish an interrupted replay into the same ``out``.
        encoder_threads: threads per video encoder (None: 1 with several workers, which
            then run episodes in parallel; the codec's default, every core, with one).
        conventions: how the new dataset keys and orients its images: ``occbench`` or
            ``libero`` (LeRobot's LIBERO layout: ``observation.images.image``/``image2``,
            rotated as LeRobot presents them; other cameras keep occbench's names, rotated
            the same way). None: the input's.
    """

    source: Path = field(metadata={"positional": True, "metavar": "DATASET_DIR"})
    out: Path = field(metadata={"metavar": "NEW_DATASET_DIR"})
    cameras: tuple[str, ...] = ("ring",)
    ring: str | tuple[float, ...] = field(default="libero", metadata={"parse": parse_ring})
    size: int | None = None
    workers: int = 1
    backend: str = field(default="local", metadata={"choices": ("local", "ray")})
    ray_address: str | None = None
    verify: bool = False
    visibility: bool = False
    resume: bool = False
    encoder_threads: int | None = field(default=None, metadata={"cli": False})
    conventions: str | None = None

    def __post_init__(self) -> None:
        from occbench.dataset.conventions import get

        if self.conventions is not None:
            get(self.conventions)  # an unknown name: one line
        check_range("--size", self.size, 16, MAX_IMAGE_SIZE, optional=True)
        check_range("--workers", self.workers, 1, 256)
        out = Path(self.out)
        if out.exists():
            raise ReplayError(f"{out} already exists; choose another --out")
        check_out("--out", out, resume=False)

    def settings(self) -> dict[str, Any]:
        """The settings the output depends on (a resume must repeat them)."""
        d = asdict(self)
        for key in ("out", "workers", "backend", "ray_address", "resume", "encoder_threads"):
            d.pop(key)
        d["source"] = str(Path(self.source).resolve())
        return json.loads(json.dumps(d))


@dataclass
class ReplaySummary:
    """What a replay did.

    Attributes:
        out: the new dataset (None when no episode could be written).
        results: one result per input episode (``status``, ``frames``, ``reason``).
        replay_s: seconds until every episode was rendered and encoded.
        assemble_s: seconds joining the fragments into the dataset.
    """

    out: Path | None
    results: list[dict[str, Any]] = field(default_factory=list)
    replay_s: float = 0.0
    assemble_s: float = 0.0

    @property
    def failed(self) -> list[dict[str, Any]]:
        """Episodes left out, with their reasons."""
        return [r for r in self.results if r["status"] != "ok"]


def plan_cameras(config: ReplayConfig, source: Source) -> tuple[tuple[CameraSpec, ...], RenderPlan]:
    """The cameras to inject and the render plan (recorded cameras first, at their size)."""
    spec = source.spec
    ring_specs = ring(config.ring)
    by_name = {c.name: c for c in ring_specs}
    wanted: list[str] = []
    for name in config.cameras:
        wanted.extend(by_name if name == "ring" else [name])
    already = set(spec.cameras) | set(source.replay_info.get("sizes", {}))
    unknown = [c for c in wanted if c not in by_name and c not in already]
    if unknown:
        raise ReplayError(
            f"unknown cameras {unknown}: name ring, a camera of the ring ({', '.join(by_name)}) "
            f"or a recorded camera ({', '.join(spec.cameras)})"
        )
    earlier = [CameraSpec(**c) for c in source.replay_info.get("extra_cameras", [])]
    inject = tuple(earlier) + tuple(
        by_name[c] for c in dict.fromkeys(wanted) if c in by_name and c not in already
    )
    size = config.size or spec.image_size
    sizes = {c: spec.image_size for c in spec.cameras}
    sizes.update(source.replay_info.get("sizes", {}))
    for cam in dict.fromkeys(wanted):
        sizes.setdefault(cam, size)
    visibility = tuple(sizes) if config.visibility else ()
    return inject, RenderPlan(sizes, visibility)


def parts_dir(out: Path) -> Path:
    """Where an unfinished replay keeps its fragments."""
    return out.with_name(f".{out.name}.parts")


def _prepare(config: ReplayConfig, source: Source) -> Path:
    out, parts = Path(config.out), parts_dir(Path(config.out))
    if out.resolve() == source.root.resolve():
        raise ReplayError("--out is the input dataset: a replay never writes into its input")
    if out.exists():
        raise ReplayError(f"{out} already exists; choose another --out")
    settings = parts / SETTINGS_FILE
    if parts.exists():
        if not config.resume:
            raise ReplayError(
                f"an interrupted replay into {out} is at {parts}: pass --resume to finish it, "
                "or delete that folder"
            )
        if settings.is_file() and json.loads(settings.read_text()) != config.settings():
            raise ReplayError(f"--resume with other settings than the replay at {parts}")
    elif config.resume:
        raise ReplayError(f"--resume: no interrupted replay into {out} ({parts} does not exist)")
    parts.mkdir(parents=True, exist_ok=True)
    write_atomic(settings, json.dumps(config.settings(), indent=2) + "\n")
    return parts


def failure(index: int, exc: Exception) -> dict[str, Any]:
    """The result of an episode whose worker died (a process or a Ray actor)."""
    return {
        "episode": index,
        "status": "failed",
        "frames": 0,
        "reason": f"its worker died ({type(exc).__name__}: {exc})",
    }


def dispatch(
    worker: tuple[type, tuple[Any, ...]],
    todo: list[int],
    workers: int,
    backend: str,
    address: str | None,
    error: type[Exception],
) -> Iterator[dict[str, Any]]:
    """Episode results from ``worker`` on this machine's processes or on Ray actors."""
    from occbench import parallel

    if backend == "ray":
        ray = parallel.connect(address, error)
        return parallel.run_on_actors(ray, worker, todo, workers, failure)
    return parallel.run_local(worker, todo, workers, failure)


def run_fragments(
    parts: Path,
    indices: list[int],
    results_of: Callable[[list[int]], Iterator[dict[str, Any]]],
    desc: str,
    progress: bool,
) -> tuple[list[dict[str, Any]], list[int], float]:
    """Render the episodes whose fragment is not whole yet; every episode's result in order.

    Returns the results, the episodes with a whole fragment and the seconds it took.
    """
    done = {i: read_fragment_record(fragment_dir(parts, i)) for i in indices}
    results = {
        i: {"episode": i, "status": "ok", "frames": r["length"], "resumed": True}
        for i, r in done.items()
        if r is not None
    }
    todo = [i for i in indices if done[i] is None]
    started = time.perf_counter()
    if todo:
        frames = 0
        with tqdm(total=len(todo), desc=desc, unit="ep", disable=not progress) as bar:
            for result in results_of(todo):
                results[result["episode"]] = result
                frames += result["frames"]
                bar.set_postfix(
                    frames=frames, failed=sum(r["status"] != "ok" for r in results.values())
                )
                bar.update()
    ordered = [results[i] for i in indices]
    whole = [i for i in indices if results[i]["status"] == "ok"]
    return ordered, whole, time.perf_counter() - started


def replay(config: ReplayConfig, progress: bool = True) -> ReplaySummary:
    """Replay every episode of ``config.source`` into ``config.out`` (see the module doc)."""
    if config.backend not in BACKENDS:
        raise ReplayError(f"--backend must be one of {', '.join(BACKENDS)}, got {config.backend!r}")
    source = Source(config.source)
    inject, plan = plan_cameras(config, source)
    parts = _prepare(config, source)
    conventions = config.conventions or source.spec.conventions
    features = output_features(
        source.features, plan.sizes, plan.visibility, source.spec.conventions, conventions
    )
    threads = config.encoder_threads or (1 if config.workers > 1 else None)
    job = Job(
        str(source.root), str(parts), inject, plan, features, config.verify, threads, conventions
    )
    indices = source.episode_indices
    started = time.perf_counter()

    def results_of(todo: list[int]) -> Iterator[dict[str, Any]]:
        worker = (ReplayWorker, (job,))
        return dispatch(
            worker, todo, config.workers, config.backend, config.ray_address, ReplayError
        )

    ordered, whole, replay_s = run_fragments(parts, indices, results_of, "replay", progress)
    if not whole:
        return ReplaySummary(None, ordered, replay_s)
    _finish(config, source, parts, whole, inject, plan, ordered)
    return ReplaySummary(
        Path(config.out), ordered, replay_s, time.perf_counter() - started - replay_s
    )


def _finish(
    config: ReplayConfig,
    source: Source,
    parts: Path,
    whole: list[int],
    inject: tuple[CameraSpec, ...],
    plan: RenderPlan,
    results: list[dict[str, Any]],
) -> None:
    """Join the fragments, write the sidecar, move the dataset into place, drop the parts."""
    from occbench import versions

    out = Path(config.out)
    staging = out.with_name(f".{out.name}.assembling")
    fragments = [fragment_dir(parts, i) for i in whole]
    assemble(fragments, staging, repo_id(out))
    records = [read_fragment_record(f) for f in fragments]
    for new_index, record in enumerate(records):
        assert record is not None
        record["episode_index"] = new_index
        sidecar.write_episode(staging, record)
    spec = replace(source.spec, conventions=config.conventions or source.spec.conventions)
    sidecar.write_spec(
        staging,
        spec,
        source.model_xml(spec.model_hash),
        {"created_with": versions.manifest(), "replayed_from": str(source.root.resolve())},
    )
    info = {
        "settings": config.settings(),
        "extra_cameras": [asdict(c) for c in inject],
        "sizes": plan.sizes,
        "visibility": list(plan.visibility),
        "cameras": records[0]["replay"]["cameras"] if records else {},
        "episodes": results,
    }
    write_atomic(staging / sidecar.SIDECAR / REPLAY_FILE, json.dumps(info, indent=2) + "\n")
    preview = fragments[0] / PREVIEW_FILE
    if preview.is_file():
        shutil.copyfile(preview, staging / sidecar.SIDECAR / PREVIEW_FILE)
    staging.rename(out)
    shutil.rmtree(parts, ignore_errors=True)
