"""occbench's LIBERO world against LIBERO's own env: steps/s and image similarity per look.

    .venv/bin/python bench/libero_render_speed.py [--tasks ID ...] [--looks NAME ...]
        [--ref-venv /work/venvs/libero-ref] [--steps 20] [--out bench/out/libero_render]

LIBERO's env runs in the reference venv (bench/libero_ref_setup.sh) through
bench/libero_ref_worker.py three times, before, amid and after occbench's runs; its
best steps/s is the baseline (the machine's cores are shared, so each side gets its
best). Each occbench look runs in its own process: LIBERO's init state 0, 20 no-op
warm-up steps, then the agent view and wrist images at 128 (PSNR against LIBERO's own,
same state), then the best of three timed windows with both cameras and with cameras off.
Writes ``results.json`` and one PNG per task (LIBERO's images, then each look's).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

TASKS = (
    "libero_10/KITCHEN_SCENE8_put_both_moka_pots_on_the_stove",
    "libero_spatial/pick_up_the_black_bowl_between_the_plate_and_the_ramekin_and_place_it_on_the_plate",
)
# name: (OCCBENCH_LIBERO_LOOK, robot_look)
LOOKS = {
    "libero": ("libero", "mesh"),
    "msaa_off": ("reflections=1,multisample=0,mesh_detail=1,texture_size=0", "mesh"),
    "reflections_off": ("reflections=0,multisample=0,mesh_detail=1,texture_size=0", "mesh"),
    "textures_512": ("reflections=0,multisample=0,mesh_detail=1,texture_size=512", "mesh"),
    "detail_50": ("reflections=0,multisample=0,mesh_detail=0.5,texture_size=512", "mesh"),
    "detail_25": ("reflections=0,multisample=0,mesh_detail=0.25,texture_size=512", "mesh"),
    "detail_10": ("reflections=0,multisample=0,mesh_detail=0.1,texture_size=512", "mesh"),
    "default": ("default", "mesh"),
    "default_simple_robot": ("default", "simple"),
}
NOOP = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])
WARMUP = 20
SIZE = 128


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio of two uint8 images, in dB."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return 99.0 if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def run_reference(tasks: list[str], venv: Path, steps: int, out: Path) -> list[dict]:
    """LIBERO's own env on each task (compare mode of bench/libero_ref_worker.py)."""
    from occbench.libero import data

    job_tasks = []
    for tid in tasks:
        suite, stem = tid.split("/", 1)
        bddl = next(p for p in data.bddl_files(suite) if p.stem == stem)
        job_tasks.append({"id": tid, "bddl": str(bddl), "init": str(data.init_file(suite, stem))})
    job = {
        "mode": "compare",
        "tasks": job_tasks,
        "out": str(out),
        "size": SIZE,
        "warmup": WARMUP,
        "speed_steps": steps,
    }
    job_file = out / "job.json"
    out.mkdir(parents=True, exist_ok=True)
    job_file.write_text(json.dumps(job))
    env = dict(os.environ, LIBERO_CONFIG_PATH=str(venv / "libero-config"), MUJOCO_GL="egl")
    worker = Path(__file__).with_name("libero_ref_worker.py")
    subprocess.run(
        [str(venv / "bin" / "python"), str(worker), str(job_file)],
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    results = []
    for i in range(len(tasks)):
        r = json.loads((out / f"{i}.json").read_text())
        if "error" in r:
            raise SystemExit(f"LIBERO's env failed on {tasks[i]}: {r['error']}")
        images = np.load(out / f"{i}.npz")
        # robosuite's images come bottom row first: flip them upright as occbench's are
        r["images"] = {
            "agentview": images["agentview"][::-1],
            "wrist": images["robot0_eye_in_hand"][::-1],
        }
        results.append(r)
    return results


def _best_rate(env: object, steps: int, windows: int = 3) -> float:
    """Steps/s of the best of ``windows`` runs of ``steps`` no-op steps (others share the CPU)."""
    import time

    env.step(NOOP)
    best = 0.0
    for _ in range(windows):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(NOOP)
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def child(task: str, look_name: str, steps: int, out: str) -> None:
    """One occbench look on one task (runs in its own process: the look is read at build)."""
    import time

    from occbench.env import OccEnv
    from occbench.libero.suite import LiberoSuite

    look, robot_look = LOOKS[look_name]
    os.environ["OCCBENCH_LIBERO_LOOK"] = look
    suite = LiberoSuite(task.split("/", 1)[0])
    path = suite.task_files()[task]
    result: dict = {"task": task, "look": look_name, "spec": look, "robot_look": robot_look}
    t0 = time.perf_counter()
    env = OccEnv(
        path,
        cameras=("agentview", "wrist"),
        image_size=SIZE,
        robot_look=robot_look,
        provider="libero",
    )
    result["build_s"] = time.perf_counter() - t0
    state = suite.init_states_for(task, env.model, base=env.get_state())[0]
    env.reset(seed=0)
    env.set_state(state)
    for _ in range(WARMUP):
        obs, *_ = env.step(NOOP)
    images = {"agentview": obs["agentview"], "wrist": obs["wrist"]}
    result["steps_per_s_cameras"] = _best_rate(env, steps)
    env.close()
    blind = OccEnv(path, cameras=(), provider="libero")
    blind.reset(seed=0)
    blind.set_state(state)
    result["steps_per_s_blind"] = _best_rate(blind, steps * 5)
    blind.close()
    np.savez_compressed(out + ".npz", **images)
    Path(out + ".json").write_text(json.dumps(result))


def main() -> int:
    """Run LIBERO's env and each look, print the table, write results and PNGs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--looks", nargs="+", default=list(LOOKS), choices=list(LOOKS))
    parser.add_argument("--ref-venv", type=Path, default=Path("/work/venvs/libero-ref"))
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("bench/out/libero_render"))
    parser.add_argument("--child", nargs=3, metavar=("TASK", "LOOK", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], args.child[1], args.steps, args.child[2])
        return 0
    from PIL import Image
    from tqdm import tqdm

    args.out.mkdir(parents=True, exist_ok=True)
    refs = [run_reference(args.tasks, args.ref_venv, args.steps, args.out / "ref_0")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(t, lk) for t in args.tasks for lk in args.looks]
        for n, (task, look_name) in enumerate(tqdm(jobs, desc="occbench looks")):
            stem = os.path.join(tmp, str(n))
            subprocess.run(
                [
                    sys.executable,
                    __file__,
                    "--steps",
                    str(args.steps),
                    "--child",
                    task,
                    look_name,
                    stem,
                ],
                check=True,
            )
            row = json.loads(Path(stem + ".json").read_text())
            row["images"] = dict(np.load(stem + ".npz"))
            rows.append(row)
            if n == len(jobs) // 2:  # LIBERO again mid-way: the CPU is shared, take its best
                refs.append(
                    run_reference(args.tasks, args.ref_venv, args.steps, args.out / "ref_1")
                )
    refs.append(run_reference(args.tasks, args.ref_venv, args.steps, args.out / "ref_2"))
    summary = []
    for i, task in enumerate(args.tasks):
        ref = refs[0][i]
        cams = max(r[i]["steps_per_s_cameras"] for r in refs)
        blind = max(r[i]["steps_per_s_blind"] for r in refs)
        print(f"\n{task}\n  LIBERO's env: {cams:.2f} steps/s with cameras, {blind:.1f} blind")
        print(
            f"  {'look':22s} {'x cams':>7s} {'x blind':>8s} {'PSNR agent':>11s} {'PSNR wrist':>11s}"
        )
        strip = [np.concatenate([ref["images"]["agentview"], ref["images"]["wrist"]], axis=0)]
        for row in (r for r in rows if r["task"] == task):
            entry = {
                "task": task,
                "look": row["look"],
                "spec": row["spec"],
                "robot_look": row["robot_look"],
                "steps_per_s_cameras": row["steps_per_s_cameras"],
                "steps_per_s_blind": row["steps_per_s_blind"],
                "libero_steps_per_s_cameras": cams,
                "libero_steps_per_s_blind": blind,
                "ratio_cameras": row["steps_per_s_cameras"] / cams,
                "ratio_blind": row["steps_per_s_blind"] / blind,
                "psnr_agentview": psnr(row["images"]["agentview"], ref["images"]["agentview"]),
                "psnr_wrist": psnr(row["images"]["wrist"], ref["images"]["wrist"]),
            }
            summary.append(entry)
            print(
                f"  {row['look']:22s} {entry['ratio_cameras']:7.2f} {entry['ratio_blind']:8.2f} "
                f"{entry['psnr_agentview']:11.2f} {entry['psnr_wrist']:11.2f}"
            )
            strip.append(np.concatenate([row["images"]["agentview"], row["images"]["wrist"]], 0))
        name = task.replace("/", "__")[:80]
        Image.fromarray(np.concatenate(strip, axis=1)).save(args.out / f"{name}.png")
    (args.out / "results.json").write_text(json.dumps(summary, indent=1))
    print(f"\nwrote {args.out}/results.json and one PNG per task")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
