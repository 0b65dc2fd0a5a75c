"""The body of a replay worker: one env built from the stored model, episodes in turn.

A worker (a local process, a Ray actor, or the command itself with one worker)
opens the input dataset read-only, builds the scene from the dataset's stored
model XML with the extra cameras injected, and for each episode it is given
re-renders it, checks it and writes its fragment. Everything it returns is plain
JSON, so any process pool can carry it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occbench.replay.errors import EpisodeError, ReplayError
from occbench.replay.fragment import fragment_dir, write_fragment
from occbench.replay.render import RenderPlan, render_episode
from occbench.replay.source import Source
from occbench.scene.cameras import CameraSpec, model_camera


@dataclass(frozen=True)
class Job:
    """What every worker of one replay does.

    Attributes:
        source: the input dataset folder.
        parts: the folder fragments are written to.
        extra_cameras: cameras injected into the stored model.
        plan: cameras and sizes to render, visibility cameras.
        features: the output dataset's features.
        verify: a mismatch with the record fails the episode.
        encoder_threads: threads per video encoder (None: the codec's default).
        conventions: how the output dataset keys and orients its images (``occbench``,
            ``libero``).
    """

    source: str
    parts: str
    extra_cameras: tuple[CameraSpec, ...]
    plan: RenderPlan
    features: dict[str, dict[str, Any]]
    verify: bool
    encoder_threads: int | None = None
    conventions: str = "occbench"


class ReplayWorker:
    """Replays episodes of one job; the env is built on first use and kept."""

    def __init__(self, job: Job) -> None:
        import occbench  # noqa: F401  (GL backend before mujoco)
        from occbench._logging import quiet_datasets, quiet_libav

        quiet_libav()
        quiet_datasets()
        self.job = job
        self.source = Source(job.source)
        self.env: Any = None
        self.target: Any = None
        self.cameras: dict[str, dict[str, Any]] = {}

    def open_env(self) -> Any:
        """The env built from the dataset's stored model, with the job's cameras (made once)."""
        if self.env is not None:
            return self.env
        from occbench.env import CAMERA_ALIASES, OccEnv

        spec = self.source.spec
        env = OccEnv(
            spec.task_id,
            cameras=(),
            image_size=spec.image_size,
            extra_cameras=self.job.extra_cameras,
            model_xml=self.source.model_xml(spec.model_hash),
        )
        if env.model_hash != spec.model_hash:
            env.close()
            raise ReplayError(
                f"the stored model hashes to {env.model_hash[:12]}, the dataset says "
                f"{spec.model_hash[:12]}: its model file was changed"
            )
        if env.problem.sha256 != spec.task_sha256:
            env.close()
            raise ReplayError(
                f"task {spec.task_id}'s file is now sha256 {env.problem.sha256[:12]}, the data "
                f"was recorded with {spec.task_sha256[:12]}: its success flags may not hold"
            )
        if self.job.plan.visibility:
            from occbench.scene.visibility import targets_of

            self.target = targets_of(env)[0]
        for cam, size in self.job.plan.sizes.items():
            name = CAMERA_ALIASES.get(cam, cam)
            self.cameras[cam] = model_camera(env.model, env.data, name, size, size)
        self.env = env
        return env

    def run(self, index: int) -> dict[str, Any]:
        """Replay one episode; its result (``status`` ok or failed, with the reason)."""
        started = time.perf_counter()
        result: dict[str, Any] = {"episode": index, "status": "failed", "frames": 0}
        try:
            episode = self.source.episode(index)
            env = self.open_env()
            rendered = render_episode(
                env, episode.states, episode.record, self.job.plan, self.target
            )
            result["frames"] = rendered.frames
            result["render_s"] = time.perf_counter() - started
            if self.job.verify and not rendered.ok:
                raise EpisodeError(index, rendered.first_mismatch())
            if self.job.verify:
                self.source.check_videos(index, rendered.frames)
            record = {
                **episode.record,
                "source_episode_index": index,
                "frame_sha256": rendered.frame_sha256,
                "replay": {
                    "verified": self.job.verify,
                    "image_mismatches": len(rendered.image_mismatches),
                    "success_mismatches": len(rendered.success_mismatches),
                    "replayed_success": rendered.replayed_success,
                    "cameras": self.cameras,
                },
            }
            spec = self.source.spec
            folder = fragment_dir(Path(self.job.parts), index)
            write_fragment(
                folder,
                spec.fps,
                self.job.features,
                spec.instruction,
                episode,
                rendered,
                record,
                self.job.encoder_threads,
                self.job.conventions,
            )
            result["status"] = "ok"
        except (EpisodeError, ReplayError) as exc:
            result["reason"] = exc.reason if isinstance(exc, EpisodeError) else str(exc)
        except Exception as exc:  # noqa: BLE001  (one episode's failure must not stop the rest)
            result["reason"] = f"{type(exc).__name__}: {exc}"
        result["seconds"] = time.perf_counter() - started
        return result

    def close(self) -> None:
        """Free the env and its GL contexts."""
        if self.env is not None:
            self.env.close()
            self.env = None
