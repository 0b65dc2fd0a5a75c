"""The occlusion certificate, measured along the scripted expert's episodes.

For each task: the scripted expert runs from each of the task's fixed init states
(or the first ``states`` of them) under the protocol (init state, the 10 warm-up
no-ops, then the expert until success or the task's max steps). Every ``every``-th
frame (frame 0 is the init state as restored, frames 1-10 follow the warm-up steps,
frame ``10 + k`` follows policy step ``k``) the critical cue's visible fraction
(``occbench.scene.visibility.visible_fraction``: against the cue's whole projection,
in-frame or not) is measured from the agent view, the wrist and every ring camera.

The approach ends at the first frame (every frame is checked, not only the sampled
ones) at which the gripper's grip site is within ``APPROACH_M`` (5 cm) of the cue or
of an object the goal puts on or in the cue (``(On bowl plate)`` with the plate as
cue: the bowl); the distance to an object is the distance from the grip site to the
nearest of its geoms' oriented bounding boxes (MuJoCo's ``geom_aabb``, 0 inside).
The warm-up and the approach are the sampled frames before that frame; an episode
that never comes that close is approach throughout.

A task passes when, averaged over its episodes,

* the agent view's mean over the whole episode is at most ``AGENT_MAX`` (0.35),
* the wrist's mean over the warm-up and the approach is at most ``WRIST_MAX`` (0.35),
* some ring camera sees at least ``RING_MIN`` (0.70) at the start (the init state).

The best fixed view of a task is the ring camera with the highest mean cue
visibility over the whole episodes (what ``suite.json`` records as ``best_view``).
Every object of interest is also measured at the init states (``cameras`` in the
JSON layout), which is what ``certify --suite`` reports for suites without a plan.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from occbench.env import CAMERA_ALIASES
from occbench.errors import OccbenchError
from occbench.scene.ring import ring
from occbench.scene.visibility import Target, resolve_target, targets_of, visible_fraction
from occbench.suite.errors import CertifyError

AGENT_MAX = 0.35
WRIST_MAX = 0.35
RING_MIN = 0.70
APPROACH_M = 0.05
EVERY = 4
"""The certificate measures every ``EVERY``th frame of the expert's episodes."""
SIZE = 128
"""Image size (pixels, square) of the measurement."""
DEPLOYED = ("agentview", "wrist")
PLACE_PREDICATES = ("On", "In")


@dataclass(frozen=True)
class CertifyConfig:
    """``occbench certify``: which tasks, measured how, and what is written.

    Attributes:
        tasks: task ids (default: the suite's).
        suite: the suite whose tasks are certified when none are named (default: every
            listed suite's).
        size: image size of the measurement.
        states: only the first N init states.
        every: measure every Nth frame of the expert's episodes.
        json: print the certificates as JSON.
        png: write a contact sheet and curves per task into this folder.
        record: write each task's best fixed view (and criticality) into its suite.json.
        criticality: also score the sighted, cue-blind and replay-blind experts over the
            init states.
        criticality_only: only the criticality certificate (the occlusion certificate is
            not measured).
        visible: instead: the agent view must see the cue (>= 0.70 over the expert's
            episodes from the first --states init states, default 3): an unoccluded
            twin's check.
        workers: episode workers for --criticality.
        runs: keep --criticality's run folders in this folder.
        scored: a finished score run whose episodes --criticality counts instead of
            scoring anew (a board's expert run, a blind policy's whole-suite run;
            repeatable).
    """

    tasks: tuple[str, ...] = field(
        default=(), metadata={"positional": True, "nargs": "*", "metavar": "TASK"}
    )
    suite: str | None = None
    size: int = SIZE
    states: int | None = None
    every: int = EVERY
    json: bool = False
    png: str | None = field(default=None, metadata={"metavar": "DIR"})
    record: bool = False
    criticality: bool = False
    criticality_only: bool = False
    visible: bool = False
    workers: int = 1
    runs: str | None = field(default=None, metadata={"metavar": "DIR"})
    scored: tuple[Path, ...] = field(default=(), metadata={"metavar": "RUN"})


@dataclass
class EpisodeTrace:
    """The critical cue's visibility along one expert episode.

    Attributes:
        init_index: the init state it started from.
        success: whether the expert reached the goal.
        frames: the sampled frame indices (0: init state; 10 + k: after policy step k).
        approach_end: the first frame with the gripper within 5 cm (len of the episode's
            frames when never).
        fractions: camera -> the cue's visible fraction at each sampled frame.
    """

    init_index: int
    success: bool
    frames: list[int]
    approach_end: int
    fractions: dict[str, list[float]] = field(default_factory=dict)

    def mean(self, camera: str) -> float:
        """The camera's mean over the sampled frames of the whole episode."""
        return float(np.mean(self.fractions[camera]))

    def approach_mean(self, camera: str) -> float:
        """The camera's mean over the sampled frames of the warm-up and the approach."""
        v = [f for t, f in zip(self.frames, self.fractions[camera], strict=True)
             if t < self.approach_end]  # fmt: skip
        return float(np.mean(v if v else self.fractions[camera][:1]))

    def start(self, camera: str) -> float:
        """The camera's fraction at the init state."""
        return float(self.fractions[camera][0])


@dataclass
class TaskCertificate:
    """A task's certificate: the cue along the expert's episodes, objects at the init states."""

    task_id: str
    critical: str
    fractions: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    """camera -> object -> visible fraction at each init state."""
    episodes: list[EpisodeTrace] = field(default_factory=list)
    every: int = EVERY
    size: int = SIZE

    def stat(self, camera: str, obj: str) -> dict[str, float]:
        """Mean and minimum visible fraction of ``obj`` in ``camera`` at the init states."""
        v = np.asarray(self.fractions[camera][obj])
        return {"mean": float(v.mean()), "min": float(v.min())}

    @property
    def cameras(self) -> list[str]:
        """Every measured camera, deployed ones first."""
        return list(self.fractions)

    @property
    def ring_cameras(self) -> list[str]:
        """The cameras other than the deployed ones."""
        return [c for c in self.fractions if c not in DEPLOYED]

    def episode_mean(self, camera: str) -> float:
        """The cue's mean visibility over whole episodes (mean of the episodes' means)."""
        return float(np.mean([e.mean(camera) for e in self.episodes]))

    def approach_mean(self, camera: str) -> float:
        """The cue's mean over the warm-up and approach (mean of the episodes' means)."""
        return float(np.mean([e.approach_mean(camera) for e in self.episodes]))

    def start_mean(self, camera: str) -> float:
        """The cue's mean visibility at the init states."""
        return self.stat(camera, self.critical)["mean"]

    @property
    def best_ring(self) -> tuple[str, float]:
        """The ring camera that sees the cue best at the start, and its mean fraction."""
        means = {c: self.start_mean(c) for c in self.ring_cameras}
        cam = max(means, key=lambda c: means[c])
        return cam, means[cam]

    @property
    def best_view(self) -> tuple[str, float]:
        """The ring camera with the highest mean cue visibility over the expert's episodes."""
        if not self.episodes:
            return self.best_ring
        means = {c: self.episode_mean(c) for c in self.ring_cameras}
        cam = max(means, key=lambda c: means[c])
        return cam, means[cam]

    def checks(self) -> dict[str, dict[str, Any]]:
        """The three conditions: measured value, threshold, whether it holds."""
        agent = self.episode_mean("agentview") if self.episodes else self.start_mean("agentview")
        wrist = self.approach_mean("wrist") if self.episodes else self.start_mean("wrist")
        cam, seen = self.best_ring
        return {
            "agent_view_episode_mean": {"value": agent, "max": AGENT_MAX, "ok": agent <= AGENT_MAX},
            "wrist_approach_mean": {"value": wrist, "max": WRIST_MAX, "ok": wrist <= WRIST_MAX},
            "best_ring_at_start": {
                "camera": cam, "value": seen, "min": RING_MIN, "ok": seen >= RING_MIN
            },
        }

    @property
    def passed(self) -> bool:
        """All three conditions hold."""
        return all(c["ok"] for c in self.checks().values())

    def as_json(self) -> dict:
        """The certificate in the documented JSON layout."""
        cam, seen = self.best_view
        out: dict[str, Any] = {
            "critical_object": self.critical,
            "passed": self.passed,
            "checks": self.checks(),
            "best_view": {"camera": cam, "episode_mean": seen},
            "size": self.size,
            "cameras": {
                cam: {obj: self.stat(cam, obj) for obj in objs}
                for cam, objs in self.fractions.items()
            },
        }
        if self.episodes:
            out["expert"] = {
                "episodes": len(self.episodes),
                "successes": sum(e.success for e in self.episodes),
                "every": self.every,
                "approach_end_frames": [e.approach_end for e in self.episodes],
            }
            out["episode"] = {
                c: {
                    "mean": self.episode_mean(c),
                    "approach_mean": self.approach_mean(c),
                    "start_mean": self.start_mean(c),
                }
                for c in self.cameras
            }
        return out


def _box_distance(data: Any, model: Any, geoms: np.ndarray, point: np.ndarray) -> float:
    """Distance from ``point`` to the nearest of the geoms' oriented bounding boxes."""
    best = np.inf
    for g in geoms:
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        rot = data.geom_xmat[g].reshape(3, 3)
        local = rot.T @ (point - data.geom_xpos[g]) - centre
        best = min(best, float(np.linalg.norm(np.maximum(np.abs(local) - half, 0.0))))
    return best


def approach_targets(env: Any, critical: Target) -> list[Target]:
    """The cue and every object the goal puts on or in it: the approach ends near one."""
    index = env.scene.index
    cue = env.problem.critical_cue.instance
    out = [critical]
    for atom in env.problem.goal:
        if atom.name not in PLACE_PREDICATES or len(atom.args) != 2:
            continue
        where = atom.args[1]
        owner = index.sites[where].owner if where in index.sites else where
        if owner == cue or where == cue:
            out.append(resolve_target(env.model, index, atom.args[0]))
    return out


def _measure(renderer: Any, env: Any, cams: Sequence[str], target: Target, size: int) -> list:
    return [
        visible_fraction(renderer, env.data, CAMERA_ALIASES.get(c, c), target, size)[0]
        for c in cams
    ]


def expert_trace(
    env: Any, renderer: Any, task_id: str, init_index: int, cams: Sequence[str],
    critical: Target, *, size: int, every: int, max_steps: int,
) -> EpisodeTrace:  # fmt: skip
    """One expert episode from init state ``init_index``, the cue measured every ``every``."""
    from occbench import protocol
    from occbench.policies.scripted import ScriptedPolicy
    from occbench.protocol import EpisodeContext

    near = approach_targets(env, critical)
    view = env.scene_view()
    trace = EpisodeTrace(init_index, False, [], -1, {c: [] for c in cams})

    def observe(frame: int) -> None:
        if trace.approach_end < 0 and min(
            _box_distance(env.data, env.model, t.geoms, view.eef_pos) for t in near
        ) <= APPROACH_M:
            trace.approach_end = frame
        if frame % every == 0:
            trace.frames.append(frame)
            for c, f in zip(cams, _measure(renderer, env, cams, critical, size), strict=True):
                trace.fractions[c].append(f)

    # the protocol's start, measured frame by frame: frame 0 the init state, 1-10 the warm-up
    obs, info = protocol.start_episode(
        env, seed=init_index, init_index=init_index, on_frame=observe
    )
    frame = protocol.WARMUP_STEPS
    policy = ScriptedPolicy()
    policy.reset(EpisodeContext(task_id, env.problem, view, seed=init_index, init_index=init_index))
    pending: list[np.ndarray] = []
    steps = 0
    while not info["success"] and steps < max_steps:
        if not pending:
            a = np.asarray(policy.act(obs), dtype=np.float64)
            pending = [a] if a.ndim == 1 else list(a)
        obs, _, _, _, info = env.step(np.clip(pending.pop(0), -1.0, 1.0))
        steps += 1
        frame += 1
        observe(frame)
    trace.success = bool(info["success"])
    if trace.approach_end < 0:
        trace.approach_end = frame + 1
    return trace


def certify_task(
    task_id: str,
    *,
    size: int = SIZE,
    states: int | None = None,
    every: int = EVERY,
    episodes: bool | None = None,
    png_dir: str | Path | None = None,
) -> TaskCertificate:
    """Measure one task over its init states (or the first ``states``), along expert episodes.

    ``episodes``: run the scripted expert (None: when it has a plan for the task; a task
    file's plan is its file name's stem); False measures the init states only.
    """
    from occbench import catalog
    from occbench.build import build_env
    from occbench.policies.scripted import ScriptedPolicy
    from occbench.scene.render import CameraRenderer

    plan_id = _stem(task_id)
    if episodes is None:
        episodes = ScriptedPolicy().unsupported(plan_id) is None

    if every < 1:
        raise CertifyError(f"--every must be at least 1, got {every}")
    if states is not None and states < 1:
        raise CertifyError(f"--states must be at least 1, got {states}")
    env = build_env(task_id, cameras=(), extra_cameras=ring("libero"))
    renderer = CameraRenderer(env.model)
    try:
        init = env.load_init_states()
        if states is not None:
            init = init[:states]
        critical, targets = targets_of(env)
        cams = ["agentview", "wrist", *(s.name for s in env.scene.camera_specs[1:])]
        cert = TaskCertificate(task_id, critical.name, every=every, size=size)
        cert.fractions = {c: {t.name: [] for t in targets} for c in cams}
        for state in init:
            env.set_state(state)
            for t in targets:
                for c, f in zip(cams, _measure(renderer, env, cams, t, size), strict=True):
                    cert.fractions[c][t.name].append(f)
        if episodes:
            max_steps = catalog.max_steps(task_id) or 600
            for i in range(len(init)):
                cert.episodes.append(
                    expert_trace(
                        env, renderer, plan_id, i, cams, critical,
                        size=size, every=every, max_steps=max_steps,
                    )  # fmt: skip
                )
        if png_dir is not None:
            env.set_state(init[0])
            _contact_sheet(env, renderer, cams, critical, cert, Path(png_dir))
            if cert.episodes:
                _curves(cert, Path(png_dir) / f"{_stem(task_id)}_curves.png")
        return cert
    finally:
        renderer.close()
        env.close()


def _stem(task_id: str) -> str:
    """A task file's stem (``scene8_moka`` of ``a/scene8_moka.bddl``), an id as it is."""
    return Path(task_id).stem if str(task_id).endswith(".bddl") else str(task_id)


def _contact_sheet(env, renderer, cams, critical, cert, out: Path) -> Path:  # type: ignore[no-untyped-def]
    """Each view at init state 0 at the measurement's size, the cue outlined, the table's value."""
    import cv2

    from occbench.viz import contact_sheet

    size = cert.size
    scale = max(1, round(192 / size))
    tiles = []
    for cam in cams:
        name = CAMERA_ALIASES.get(cam, cam)
        img = renderer.render(env.data, [name], size)[name].copy()
        _, mask = visible_fraction(renderer, env.data, name, critical, size)
        img = cv2.resize(img, (size * scale, size * scale), interpolation=cv2.INTER_NEAREST)
        mask = cv2.resize(mask.astype(np.uint8), img.shape[1::-1], interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(img, contours, -1, (255, 0, 255), 2)
        frac = cert.fractions[cam][cert.critical][0]  # the value the table is made of
        tiles.append((f"{cam}: {frac:.2f} visible", img))
    verdict = "PASS" if cert.passed else "FAIL"
    label = f"{cert.task_id}: {critical.name} (outlined), init state 0, {size} px - {verdict}"
    return contact_sheet([(label, tiles)], out / f"{_stem(cert.task_id)}.png")


def _curves(cert: TaskCertificate, path: Path) -> Path:
    """The cue's visibility over the episode per camera: episode 0 bold, the others faint."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from occbench import protocol

    cams = cert.cameras
    fig, axes = plt.subplots(1, len(cams), figsize=(2.2 * len(cams), 2.4), sharey=True)
    for ax, cam in zip(np.atleast_1d(axes), cams, strict=True):
        for k, e in enumerate(cert.episodes):
            steps = np.asarray(e.frames) - protocol.WARMUP_STEPS
            ax.plot(steps, e.fractions[cam], color="C0", lw=1.6 if k == 0 else 0.5,
                    alpha=1.0 if k == 0 else 0.3)  # fmt: skip
        e0 = cert.episodes[0]
        ax.axvline(e0.approach_end - protocol.WARMUP_STEPS, color="C3", lw=0.8, ls="--")
        ax.set_title(f"{cam}\nmean {cert.episode_mean(cam):.2f}", fontsize=8)
        ax.set_xlabel("policy step", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_ylim(-0.03, 1.03)
    np.atleast_1d(axes)[0].set_ylabel(f"{cert.critical} visible", fontsize=7)
    verdict = "PASS" if cert.passed else "FAIL"
    fig.suptitle(
        f"{cert.task_id}: {len(cert.episodes)} expert episodes, every {cert.every}th frame, "
        f"{cert.size} px (dashed: approach ends, episode 0) - {verdict}", fontsize=8
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def certify(task_ids: Sequence[str], **kwargs) -> dict[str, TaskCertificate]:  # type: ignore[no-untyped-def]
    """Certificates of several tasks."""
    return {t: certify_task(t, **kwargs) for t in task_ids}


def format_table(certs: dict[str, TaskCertificate]) -> str:
    """Per task and camera: the cue's episode mean (agent view, ring), approach mean (wrist).

    Without episodes (init states only): the mean (min) over the init states.
    """
    cams = list(next(iter(certs.values())).fractions) if certs else []
    head = f"{'task':14s} {'critical object':30s} " + " ".join(f"{c:>9s}" for c in cams)
    head += "  best view   verdict"
    lines = [head, "-" * len(head)]
    for task_id, cert in certs.items():
        cells = []
        for c in cams:
            if cert.episodes:
                v = cert.approach_mean(c) if c == "wrist" else cert.episode_mean(c)
                cells.append(f"{v:.2f}/{cert.start_mean(c):.2f}".rjust(9))
            else:
                s = cert.stat(c, cert.critical)
                cells.append(f"{s['mean']:.2f}({s['min']:.2f})".rjust(9))
        verdict = "pass" if cert.passed else "FAIL"
        failed = [k for k, v in cert.checks().items() if not v["ok"]]
        view = cert.best_view[0]
        lines.append(
            f"{task_id:14s} {cert.critical:30s} " + " ".join(cells)
            + f"  {view:10s}  {verdict}" + (f" ({', '.join(failed)})" if failed else "")
        )  # fmt: skip
    if certs and next(iter(certs.values())).episodes:
        lines.append(
            "cells: episode mean / init-state mean (wrist: warm-up + approach mean / init-state "
            "mean); best view: highest episode mean among the ring cameras"
        )
    return "\n".join(lines)


@dataclass
class ObjectReport:
    """How visible a task's objects of interest are from the deployed cameras at its init states.

    What ``certify`` reports for task files without a ``Critical cue:`` (LIBERO's own
    suites): their ``:obj_of_interest`` (instances or region keys, measured as the body
    that holds the region).
    """

    task_id: str
    fractions: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    """camera -> object -> visible fraction at each init state."""
    unmeasured: list[str] = field(default_factory=list)
    """Objects of interest that name no object (regions of the table)."""

    def stat(self, camera: str, obj: str) -> dict[str, float]:
        """Mean and minimum visible fraction of ``obj`` in ``camera``."""
        v = np.asarray(self.fractions[camera][obj])
        return {"mean": float(v.mean()), "min": float(v.min())}

    def as_json(self) -> dict:
        """Per camera and object: mean and min over the init states; what was not measured."""
        cams = {
            cam: {obj: self.stat(cam, obj) for obj in objs} for cam, objs in self.fractions.items()
        }
        return {"cameras": cams, "unmeasured": list(self.unmeasured)}


def has_cue(task_id: str) -> bool:
    """Whether the task's sheet names a critical cue."""
    from occbench import catalog

    return catalog.load(task_id).critical_cue is not None


def certify_objects(
    task_id: str, *, size: int = SIZE, states: int | None = None, cameras: Sequence[str] = DEPLOYED
) -> ObjectReport:
    """The objects of interest's visible fractions from ``cameras`` at the init states."""
    from occbench.build import build_env
    from occbench.scene.render import CameraRenderer

    if states is not None and states < 1:
        raise CertifyError(f"--states must be at least 1, got {states}")
    env = build_env(task_id, cameras=())
    renderer = CameraRenderer(env.model)
    try:
        init = env.load_init_states()[:states]
        names = env.problem.obj_of_interest
        if not names:
            raise CertifyError(f"{task_id}: no :obj_of_interest and no 'Critical cue:' line")
        targets = []
        report = ObjectReport(task_id)
        for n in names:
            try:
                targets.append(resolve_target(env.model, env.scene.index, n))
            except (OccbenchError, KeyError):  # a region of the table: a patch, not an object
                report.unmeasured.append(n)
        report.fractions = {c: {t.name: [] for t in targets} for c in cameras}
        for state in init:
            env.set_state(state)
            for t in targets:
                for c, f in zip(cameras, _measure(renderer, env, cameras, t, size), strict=True):
                    report.fractions[c][t.name].append(f)
        return report
    finally:
        renderer.close()
        env.close()


def _label(task: str) -> str:
    """A task given by its path, as its suite's id (``libero_goal_occluded/<stem>``)."""
    from occbench import catalog

    if not task.endswith(".bddl"):
        return task
    found = catalog.find_task(task)
    return found[1] if found is not None else task


def format_objects_table(reports: dict[str, ObjectReport]) -> str:
    """Per task and object of interest: mean (min) visible fraction per deployed camera."""
    cams = list(next(iter(reports.values())).fractions) if reports else []
    head = f"{'task':58s} {'object of interest':34s} " + " ".join(f"{c:>11s}" for c in cams)
    lines = [head, "-" * len(head)]
    for task, rep in reports.items():
        task_id = _label(task)
        for obj in next(iter(rep.fractions.values())):
            cells = [
                f"{rep.stat(c, obj)['mean']:.2f}({rep.stat(c, obj)['min']:.2f})".rjust(11)
                for c in cams
            ]
            lines.append(f"{task_id[:58]:58s} {obj[:34]:34s} " + " ".join(cells))
        for obj in rep.unmeasured:
            lines.append(f"{task_id[:58]:58s} {obj[:34]:34s} " + "(a table region: not measured)")
    return "\n".join(lines)
