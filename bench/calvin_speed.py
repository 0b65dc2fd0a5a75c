"""CALVIN ring replay speed: occbench's frame loop against a bare PyBullet loop, per renderer,
and 1 -> 2 worker scaling of the whole replay.

    .venv/bin/python bench/calvin_speed.py [--checkout PATH] [--frames 40] [--size 200]

Needs ``make setup-calvin`` (pybullet, and calvin_env's requirements: the states are
recorded by CALVIN's own ``PlayTableSimEnv`` first, into a temporary folder).

1. Ring frames/s. On the same CALVIN states and the same four ring cameras
   (30/216/288/overhead), in one process per renderer (EGL, once loaded, renders
   everything in its process): occbench's ``FrameRenderer.frame`` (restore, render
   the ring, read the state back and check it) against a bare loop (the same
   restore, then ``p.getCameraImage`` per camera with matrices computed once, as
   CALVIN's ``StaticCamera`` calls it, and with the segmentation mask turned off as
   occbench does). The loops take turns frame by frame and each frame's best of
   ``--repeats`` is kept (the machine is shared). Goal: occbench at least 0.9x the bare
   loop.
2. The whole replay against the bare loop: ``replay_calvin`` end to end (set-up, render,
   encode, assemble) with 2 workers on 60-frame episodes, against the bare loop run in 2
   processes at once over the same frames. Goal: at least 0.9x. ``--only-whole`` runs
   only this.
3. Worker scaling: the frame loop in one process, then in two at once; and
   ``replay_calvin`` end to end (worker start-up, render, encode; assembling excluded)
   with 1 and 2 workers on the same split, frames/s over the replay.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CHECKOUT = REPO.parent / "shared" / "third_party" / "calvin_env"


def make_split(checkout: Path, work: Path, episodes: int, length: int) -> Path:
    from occbench.calvin.reference import git_copy, run_child

    repo = git_copy(checkout, work)
    out = work / "split"
    run_child(
        repo,
        "make-split",
        str(repo),
        str(out),
        "--scene",
        "D",
        "--episodes",
        str(episodes),
        "--length",
        str(length),
        "--seed",
        "3",
    )
    return out


def frame_loop(checkout: Path, split: Path, renderer: str, size: int, repeats: int) -> dict:
    """Child process: occbench's frame loop against the bare loop (interleaved per frame)."""
    import numpy as np

    from occbench.calvin.cameras import calvin_ring
    from occbench.calvin.render import FrameRenderer
    from occbench.calvin.scene import CalvinScene, load_setup
    from occbench.calvin.source import CalvinSplit

    setup = load_setup(checkout, "D")
    data = CalvinSplit(split)
    frames = [f for row in range(len(data)) for f in data.frames(data.episode(row))]
    scene = CalvinScene(setup, renderer, size)
    ring = calvin_ring(setup.static_camera, setup.robot_base, "calvin", size)
    ours = FrameRenderer(scene, ring)
    p, cid = scene.p, scene.cid
    mats = [(c.width, c.height, c.view_matrix(), c.projection_matrix()) for c in ring]
    ours.frame(frames[0])  # EGL's first renders (no shadows) are discarded inside

    def ours_one(f) -> float:
        t = time.perf_counter()
        ours.frame(f)
        return time.perf_counter() - t

    def bare_one(f, flags: int | None) -> float:
        t = time.perf_counter()
        scene.restore(f.robot_obs, f.scene_obs)
        for w, h, view, proj in mats:
            if flags is None:
                img = p.getCameraImage(w, h, view, proj, physicsClientId=cid)
            else:
                img = p.getCameraImage(w, h, view, proj, flags=flags, physicsClientId=cid)
            np.reshape(img[2], (h, w, 4))[:, :, :3]
        return time.perf_counter() - t

    # frame by frame, the three loops in turn, so that the load of a shared machine falls
    # on all three alike; per frame the best of ``repeats``
    best = {k: np.full(len(frames), np.inf) for k in ("ours", "bare", "bare_with_mask")}
    for _ in range(repeats):
        for i, f in enumerate(frames):
            best["ours"][i] = min(best["ours"][i], ours_one(f))
            best["bare"][i] = min(best["bare"][i], bare_one(f, p.ER_NO_SEGMENTATION_MASK))
            best["bare_with_mask"][i] = min(best["bare_with_mask"][i], bare_one(f, None))
    scene.close()
    n = len(frames)
    total = {k: float(v.sum()) for k, v in best.items()}
    return {
        "renderer": scene.renderer,
        "frames": n,
        "cameras": len(ring),
        "size": size,
        **{f"{k}_frames_per_s": n / v for k, v in total.items()},
        "ratio": total["bare"] / total["ours"],
        "ratio_vs_bare_with_mask": total["bare_with_mask"] / total["ours"],
        "median_frame_ratio": float(np.median(best["bare"] / best["ours"])),
    }


def loop_only(checkout: Path, split: Path, size: int) -> float:
    """Child process: seconds of occbench's frame loop over the split (TinyRenderer)."""
    from occbench.calvin.cameras import calvin_ring
    from occbench.calvin.render import FrameRenderer
    from occbench.calvin.scene import CalvinScene, load_setup
    from occbench.calvin.source import CalvinSplit

    setup = load_setup(checkout, "D")
    data = CalvinSplit(split)
    frames = [f for row in range(len(data)) for f in data.frames(data.episode(row))]
    scene = CalvinScene(setup, "tiny", size)
    ours = FrameRenderer(scene, calvin_ring(setup.static_camera, setup.robot_base, "calvin", size))
    t = time.perf_counter()
    for f in frames:
        ours.frame(f)
    return time.perf_counter() - t


def bare_only(checkout: Path, split: Path, size: int) -> float:
    """Child process: seconds of the bare loop over the split (TinyRenderer): restore, then
    ``getCameraImage`` per ring camera, matrices computed once, no segmentation mask."""
    import numpy as np

    from occbench.calvin.cameras import calvin_ring
    from occbench.calvin.scene import CalvinScene, load_setup
    from occbench.calvin.source import CalvinSplit

    setup = load_setup(checkout, "D")
    data = CalvinSplit(split)
    frames = [f for row in range(len(data)) for f in data.frames(data.episode(row))]
    scene = CalvinScene(setup, "tiny", size)
    ring = calvin_ring(setup.static_camera, setup.robot_base, "calvin", size)
    mats = [(c.width, c.height, c.view_matrix(), c.projection_matrix()) for c in ring]
    p, cid, flags = scene.p, scene.cid, scene.p.ER_NO_SEGMENTATION_MASK
    t = time.perf_counter()
    for f in frames:
        scene.restore(f.robot_obs, f.scene_obs)
        for w, h, view, proj in mats:
            img = p.getCameraImage(w, h, view, proj, flags=flags, physicsClientId=cid)
            np.reshape(img[2], (h, w, 4))[:, :, :3]
    return time.perf_counter() - t


def whole_vs_bare(checkout: Path, split: Path, work: Path, size: int, workers: int) -> dict:
    """The whole replay end to end (``replay_calvin`` from call to return: set-up, render,
    encode, assemble) with ``workers`` workers against the bare loop in as many processes
    at once over the same split, in frames/s; the goal is a ratio >= 0.9."""
    from occbench.calvin import CalvinReplayConfig, replay_calvin

    cmd = [
        sys.executable, __file__, "--checkout", str(checkout), "--size", str(size),
        "--child-bare", str(split),
    ]  # fmt: skip
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(workers)]
    bare_s = max(float(p.communicate()[0].split()[-1]) for p in procs)
    dest = work / "whole"
    shutil.rmtree(dest, ignore_errors=True)
    t = time.perf_counter()
    s = replay_calvin(
        CalvinReplayConfig(split, dest, checkout, size=size, renderer="tiny", workers=workers),
        progress=False,
    )
    whole_s = time.perf_counter() - t
    assert not s.failed, s.failed
    frames = sum(r["frames"] for r in s.results)
    bare_fps = workers * frames / bare_s  # each bare process renders every frame
    return {
        "frames": frames,
        "episodes": len(s.results),
        "bare_fps": bare_fps,
        "whole_fps": frames / whole_s,
        "replay_fps": frames / s.replay_s,
        "ratio": frames / whole_s / bare_fps,
        "ratio_without_assembling": frames / s.replay_s / bare_fps,
    }


def render_scaling(checkout: Path, split: Path, size: int) -> dict:
    """The frame loop in one process, then in two at once (each over the same frames)."""
    cmd = [
        sys.executable, __file__, "--checkout", str(checkout), "--size", str(size),
        "--child-loop", str(split),
    ]  # fmt: skip
    one = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)]
    t1 = max(float(p.communicate()[0].split()[-1]) for p in one)
    two = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    t2 = max(float(p.communicate()[0].split()[-1]) for p in two)
    return {"one_s": t1, "two_s": t2, "speedup": 2 * t1 / t2}


def scaling(checkout: Path, split: Path, work: Path, size: int) -> dict:
    from occbench.calvin import CalvinReplayConfig, replay_calvin

    out = {}
    for workers in (1, 2):
        dest = work / f"out_{workers}"
        shutil.rmtree(dest, ignore_errors=True)
        s = replay_calvin(
            CalvinReplayConfig(
                split, dest, checkout, "D", size=size, renderer="tiny", workers=workers
            ),
            progress=False,
        )
        frames = sum(r["frames"] for r in s.results)
        assert not s.failed, s.failed
        busy = sum(r["seconds"] for r in s.results) / workers  # episode time, start excluded
        out[workers] = {
            "frames": frames,
            "replay_s": s.replay_s,
            "fps": frames / s.replay_s,
            "steady_fps": frames / busy,
        }
    out["speedup"] = out[2]["fps"] / out[1]["fps"]
    out["steady_speedup"] = out[2]["steady_fps"] / out[1]["steady_fps"]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkout", type=Path, default=DEFAULT_CHECKOUT)
    ap.add_argument("--frames", type=int, default=40, help="frames of the speed loop")
    ap.add_argument("--size", type=int, default=200, help="ring image size")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--renderers", default="tiny,egl")
    ap.add_argument("--scaling-episodes", type=int, default=4, help="0: skip the scaling run")
    ap.add_argument("--scaling-length", type=int, default=30)
    ap.add_argument("--child", nargs=2, metavar=("SPLIT", "RENDERER"), help=argparse.SUPPRESS)
    ap.add_argument("--child-loop", metavar="SPLIT", help=argparse.SUPPRESS)
    ap.add_argument("--child-bare", metavar="SPLIT", help=argparse.SUPPRESS)
    ap.add_argument("--whole-episodes", type=int, default=4, help="0: skip the whole replay")
    ap.add_argument("--whole-length", type=int, default=60)
    ap.add_argument("--whole-workers", type=int, default=2)
    ap.add_argument("--only-whole", action="store_true", help="run only the whole-replay ratio")
    args = ap.parse_args()
    if args.child_bare:
        print(bare_only(args.checkout, Path(args.child_bare), args.size))
        return 0
    if args.child_loop:
        print(loop_only(args.checkout, Path(args.child_loop), args.size))
        return 0
    if args.child:
        split, renderer = args.child
        print(json.dumps(frame_loop(args.checkout, Path(split), renderer, args.size, args.repeats)))
        return 0
    with tempfile.TemporaryDirectory(prefix="calvin_speed.") as tmp:
        work = Path(tmp)
        if args.whole_episodes:
            (work / "whole").mkdir()
            long = make_split(args.checkout, work / "whole", args.whole_episodes, args.whole_length)
            w = whole_vs_bare(args.checkout, long, work / "whole", args.size, args.whole_workers)
            print(
                f"whole replay (tiny, {w['episodes']} x {args.whole_length}-frame episodes, "
                f"{args.whole_workers} workers, ring of 4 at {args.size}): "
                f"{w['whole_fps']:.2f} frames/s end to end ({w['replay_fps']:.2f} without "
                f"assembling); bare loop in {args.whole_workers} processes {w['bare_fps']:.2f} "
                f"-> {w['ratio']:.2f}x ({w['ratio_without_assembling']:.2f}x) (goal >= 0.9x)"
            )
        if args.only_whole:
            return 0
        split = make_split(args.checkout, work, 2, args.frames // 2)
        for renderer in args.renderers.split(","):
            cmd = [
                sys.executable,
                __file__,
                "--checkout",
                str(args.checkout),
                "--size",
                str(args.size),
                "--repeats",
                str(args.repeats),
                "--child",
                str(split),
                renderer,
            ]
            done = subprocess.run(cmd, capture_output=True, text=True)
            if done.returncode != 0:
                print(f"{renderer}: failed\n{done.stderr[-2000:]}")
                continue
            r = json.loads(done.stdout.strip().splitlines()[-1])
            print(
                f"ring frames/s ({r['renderer']}, {r['cameras']} cameras at {r['size']}, "
                f"{r['frames']} frames): occbench {r['ours_frames_per_s']:.2f}, bare loop "
                f"{r['bare_frames_per_s']:.2f} -> {r['ratio']:.2f}x (goal >= 0.9x); bare loop "
                f"with the segmentation mask {r['bare_with_mask_frames_per_s']:.2f} -> "
                f"{r['ratio_vs_bare_with_mask']:.2f}x; median per-frame ratio "
                f"{r['median_frame_ratio']:.2f}x"
            )
        if args.scaling_episodes:
            (work / "scaling").mkdir()
            big = make_split(
                args.checkout, work / "scaling", args.scaling_episodes, args.scaling_length
            )
            r = render_scaling(args.checkout, big, args.size)
            print(
                f"frame loop (tiny, ring of 4): 1 process {r['one_s']:.1f} s, 2 processes at "
                f"once {r['two_s']:.1f} s each -> {r['speedup']:.2f}x throughput"
            )
            s = scaling(args.checkout, big, work, args.size)
            print(
                f"replay (tiny, {s[1]['frames']} frames, encode included): 1 worker "
                f"{s[1]['fps']:.2f} frames/s, 2 workers {s[2]['fps']:.2f} -> {s['speedup']:.2f}x; "
                f"steady state (per-episode worker time, start excluded) "
                f"{s[1]['steady_fps']:.2f} -> {s[2]['steady_fps']:.2f} = {s['steady_speedup']:.2f}x"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
