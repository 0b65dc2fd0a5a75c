"""occbench's LIBERO world against LIBERO's own env: steps/s and image similarity per look.

    .venv/bin/python bench/libero_render_speed.py [--tasks ID ...] [--looks NAME ...]
        [--ref-venv /work/venvs/libero-ref] [--steps 20] [--rounds 5]
        [--out bench/out/libero_render] [--cameras-off-only]

Images: LIBERO's env (bench/libero_ref_worker.py in the reference venv,
bench/libero_ref_setup.sh) and occbench each restore LIBERO's init state 0 and take 20
no-op steps; the agent view and wrist at 128 are compared by PSNR, per look.
Speed: LIBERO's env is held open by bench/libero_speed_server.py and timed in turn with
occbench's, round by round (the machine's cores are shared: both sides of a round see the
same load); the ratio is the median over rounds of LIBERO's time over occbench's for the
same no-op steps, with agent view + wrist at 128, and with cameras off. The cameras-off
rounds also time occbench on robosuite's own control path (``lean_control`` and
``outputs_elsewhere`` off: occbench before ``occbench.scene.control``), same rounds.
Writes ``results.json`` and one PNG per task (LIBERO's images, then each look's).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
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


class LiberoServer:
    """LIBERO's env in the reference venv, timed on request (bench/libero_speed_server.py)."""

    def __init__(self, venv: Path, bddl: str, init: str) -> None:
        env = dict(os.environ, LIBERO_CONFIG_PATH=str(venv / "libero-config"), MUJOCO_GL="egl")
        server = Path(__file__).with_name("libero_speed_server.py")
        self.proc = subprocess.Popen(
            [str(venv / "bin" / "python"), str(server), bddl, init, str(SIZE)],
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        while (line := self.proc.stdout.readline()) and line.strip() != "ready":
            pass
        if not line:
            raise SystemExit(f"LIBERO's env did not start on {bddl}")

    def time(self, kind: str, steps: int) -> float:
        """Seconds LIBERO's env takes for ``steps`` no-op steps (``cams`` or ``blind``)."""
        self.proc.stdin.write(f"{kind} {steps}\n")
        self.proc.stdin.flush()
        return float(self.proc.stdout.readline())

    def close(self) -> None:
        """Stop the server."""
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def _occbench_env(
    task: str, look_name: str | None, cameras: bool, robosuite_path: bool = False
) -> tuple[object, object]:
    """An occbench env of the task in a look, at LIBERO's init state 0 after the warm-up.

    ``robosuite_path``: every control substep through robosuite's own code and its
    per-step outputs computed (occbench before ``occbench.scene.control``), the baseline
    of the cameras-off row.
    """
    from occbench.env import OccEnv
    from occbench.libero.suite import LiberoSuite

    suite = LiberoSuite(task.split("/", 1)[0])
    robot_look = None
    if look_name is not None:
        os.environ["OCCBENCH_LIBERO_LOOK"], robot_look = LOOKS[look_name]
    env = OccEnv(
        suite.task_files()[task],
        cameras=("agentview", "wrist") if cameras else (),
        image_size=SIZE,
        robot_look=robot_look,
        provider="libero",
    )
    if robosuite_path:
        env.scene.lean_control = False
        env.scene.outputs_elsewhere = False
    state = suite.init_states_for(task, env.model, base=env.get_state())[0]
    env.reset(seed=0)
    env.set_state(state)
    obs = None
    for _ in range(WARMUP):
        obs, *_ = env.step(NOOP)
    return env, obs


def _timed(env: object, steps: int) -> float:
    import time

    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(NOOP)
    return time.perf_counter() - t0


def _rounds(
    server: LiberoServer, env: object, kind: str, steps: int, rounds: int, base: object = None
) -> dict:
    """Alternate LIBERO's and occbench's timings; medians of both and of their ratio.

    ``base``: a second occbench env timed in the same rounds (robosuite's own control
    path), reported as ``robosuite_path_steps_per_s`` and ``robosuite_path_ratio``.
    """
    _timed(env, 2)
    server.time(kind, 2)
    if base is not None:
        _timed(base, 2)
    ours, theirs, bases = [], [], []
    for _ in range(rounds):
        theirs.append(server.time(kind, steps))
        ours.append(_timed(env, steps))
        if base is not None:
            bases.append(_timed(base, steps))
    out = {
        "steps_per_s": steps / float(np.median(ours)),
        "libero_steps_per_s": steps / float(np.median(theirs)),
        "ratio": float(np.median(np.array(theirs) / np.array(ours))),
    }
    if bases:
        out["robosuite_path_steps_per_s"] = steps / float(np.median(bases))
        out["robosuite_path_ratio"] = float(np.median(np.array(theirs) / np.array(bases)))
    return out


def main() -> int:
    """Time LIBERO's env and each look in turn, print the table, write results and PNGs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--looks", nargs="+", default=list(LOOKS), choices=list(LOOKS))
    parser.add_argument("--ref-venv", type=Path, default=Path("/work/venvs/libero-ref"))
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("bench/out/libero_render"))
    parser.add_argument("--cameras-off-only", action="store_true", help="time no look")
    args = parser.parse_args()
    if args.cameras_off_only:
        args.looks = []
    from PIL import Image
    from tqdm import tqdm

    from occbench.libero import data

    args.out.mkdir(parents=True, exist_ok=True)
    refs = run_reference(args.tasks, args.ref_venv, args.steps, args.out / "ref")
    summary = []
    for task, ref in zip(args.tasks, refs, strict=True):
        suite, stem = task.split("/", 1)
        bddl = str(next(p for p in data.bddl_files(suite) if p.stem == stem))
        server = LiberoServer(args.ref_venv, bddl, str(data.init_file(suite, stem)))
        try:
            blind_env, _ = _occbench_env(task, None, cameras=False)
            base_env, _ = _occbench_env(task, None, cameras=False, robosuite_path=True)
            blind = _rounds(server, blind_env, "blind", args.steps * 5, args.rounds, base_env)
            blind_env.close()
            base_env.close()
            summary.append({"task": task, "look": "cameras_off", "blind": blind})
            strip = [np.concatenate([ref["images"]["agentview"], ref["images"]["wrist"]], 0)]
            print(f"\n{task}")
            print(
                f"  cameras off: occbench {blind['steps_per_s']:.1f} steps/s, LIBERO "
                f"{blind['libero_steps_per_s']:.1f}: x{blind['ratio']:.2f} (robosuite's control "
                f"path: {blind['robosuite_path_steps_per_s']:.1f}, "
                f"x{blind['robosuite_path_ratio']:.2f})"
            )
            head = ("look", "steps/s", "LIBERO", "x cams", "PSNR agent", "PSNR wrist")
            print("  {:22s} {:>8s} {:>7s} {:>7s} {:>11s} {:>11s}".format(*head))
            for look_name in tqdm(args.looks, desc=stem[:30], leave=False):
                env, obs = _occbench_env(task, look_name, cameras=True)
                cams = _rounds(server, env, "cams", args.steps, args.rounds)
                env.close()
                entry = {
                    "task": task,
                    "look": look_name,
                    "spec": LOOKS[look_name][0],
                    "robot_look": LOOKS[look_name][1],
                    "cameras": cams,
                    "blind": blind,
                    "psnr_agentview": psnr(obs["agentview"], ref["images"]["agentview"]),
                    "psnr_wrist": psnr(obs["wrist"], ref["images"]["wrist"]),
                }
                summary.append(entry)
                row = (look_name, cams["steps_per_s"], cams["libero_steps_per_s"], cams["ratio"])
                psnrs = (entry["psnr_agentview"], entry["psnr_wrist"])
                print(
                    "  {:22s} {:8.2f} {:7.2f} {:7.2f} {:11.2f} {:11.2f}".format(*row, *psnrs),
                    flush=True,
                )
                strip.append(np.concatenate([obs["agentview"], obs["wrist"]], 0))
        finally:
            server.close()
        name = task.replace("/", "__")[:80]
        Image.fromarray(np.concatenate(strip, axis=1)).save(args.out / f"{name}.png")
    (args.out / "results.json").write_text(json.dumps(summary, indent=1))
    print(f"\nwrote {args.out}/results.json and one PNG per task")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
