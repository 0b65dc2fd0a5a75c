"""occbench against LIBERO's own env on the same task and init state (issue 13, points 4 and 6).

    .venv/bin/python bench/libero_compare.py [--tasks ID,ID] [--out out/libero_compare]
        [--venv /work/venvs/libero-ref] [--size 128] [--warmup 20] [--speed-steps 20]
        [--libero-fixtures centre|drawn]
    .venv/bin/python bench/libero_compare.py --joints [--tasks ...]

LIBERO's side runs in the reference venv (``bench/libero_ref_setup.sh``: robosuite 1.5.2,
rpent-libero 0.2.0, the asset wheels) as a subprocess driving ``bench/libero_ref_worker.py``;
occbench's side runs here. Per task, from LIBERO's init state 0 in both:

- every object's position difference right after restoring the state and after
  ``--warmup`` no-op steps (goal: under 2 mm), fixtures reported apart;
- fixtures: LIBERO draws each fixture anew at every reset, uniformly in its BDDL region
  (1-2 cm wide) and yaw range, into the model (no init state holds it); occbench puts it at
  the region's centre and mid-yaw. ``--libero-fixtures centre`` (default) pins LIBERO's
  draw there too (``bench/libero_ref_worker.py``), so the difference is the models';
  ``drawn`` keeps LIBERO's draw, and each fixture's region half-diagonal (the most a draw
  can lie from the centre) is reported beside it;
- the agent views side by side (``<out>/<task>.png``: LIBERO | occbench | difference x4)
  and their PSNR;
- env steps/s of both with agentview + wrist at ``--size`` and with cameras off, timed in
  this run one after the other.

``--joints`` checks instead that occbench's rebuild of LIBERO's joint order (names, qpos
and dof addresses, state size) equals the reference model's, for every task given (all
130 by default), and counts the matches. Writes ``<out>/report.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from occbench.libero import data
from occbench.libero.state_map import occbench_joint_name
from occbench.libero.suite import LiberoSuite

NOOP = np.array([0, 0, 0, 0, 0, 0, -1.0])
WORKER = Path(__file__).with_name("libero_ref_worker.py")
SCENES_90 = ("KITCHEN_SCENE1_", "KITCHEN_SCENE2_", "KITCHEN_SCENE4_", "KITCHEN_SCENE7_",
             "KITCHEN_SCENE8_")


def default_tasks() -> list[str]:
    """One task per suite, plus the first libero_90 task of kitchen scenes 1, 2, 4, 7, 8."""
    out = []
    for suite in ("libero_spatial", "libero_object", "libero_goal", "libero_10"):
        out.append(next(iter(LiberoSuite(suite).task_files())))
    tasks_90 = list(LiberoSuite("libero_90").task_files())
    for scene in SCENES_90:
        out.append(next(t for t in tasks_90 if t.split("/")[1].startswith(scene)))
    return out


def all_tasks() -> list[str]:
    """Every task of the five suites."""
    return [t for s in data.SUITES for t in LiberoSuite(s).task_files()]


def suite_of(task_id: str) -> LiberoSuite:
    """The suite of a ``<suite>/<stem>`` id."""
    return LiberoSuite(task_id.split("/", 1)[0])


def run_reference(job: dict, venv: Path, log: Path) -> dict[str, dict]:
    """Run the worker in the reference venv (its stderr to ``log``); its result per task id."""
    python = venv / "bin" / "python"
    if not python.is_file():
        raise SystemExit(f"error: no reference venv at {venv}: run bench/libero_ref_setup.sh")
    with tempfile.TemporaryDirectory(prefix="libero_ref_") as tmp:
        job = {**job, "out": tmp}
        job_file = Path(tmp) / "job.json"
        job_file.write_text(json.dumps(job))
        env = {**os.environ, "LIBERO_CONFIG_PATH": str(venv / "libero-config")}
        env.setdefault("MUJOCO_GL", "egl")
        env.pop("PYTHONPATH", None)
        with log.open("w") as err:
            proc = subprocess.Popen(
                [str(python), str(WORKER), str(job_file)], env=env, text=True,
                stdout=subprocess.PIPE, stderr=err,
            )
            assert proc.stdout is not None
            for line in proc.stdout:  # one line per task: progress
                print(f"reference: {line.strip()}", flush=True)
            if proc.wait() != 0:
                raise SystemExit(f"error: the reference worker failed; see {log}")
        out = {}
        for i, task in enumerate(job["tasks"]):
            result = json.loads((Path(tmp) / f"{i}.json").read_text())
            npz = Path(tmp) / f"{i}.npz"
            if npz.is_file():
                with np.load(npz) as z:
                    result["images"] = {k: z[k] for k in z.files}
            out[task["id"]] = result
    return out


def reference_job(tasks: list[str], mode: str, args: argparse.Namespace) -> dict:
    """The worker's job for these tasks."""
    rows = []
    for tid in tasks:
        suite = suite_of(tid)
        bddl, init = suite.task_files()[tid], suite.init_state_file(tid)
        rows.append({"id": tid, "bddl": str(bddl), "init": str(init)})
    return {
        "mode": mode, "tasks": rows, "size": args.size, "warmup": args.warmup,
        "speed_steps": args.speed_steps, "fixtures": args.libero_fixtures,
    }


# -- joint order -------------------------------------------------------------------------


def check_joints(tid: str, ref: dict) -> dict:
    """occbench's rebuild of LIBERO's joint layout against the reference model's."""
    from occbench.env import OccEnv

    suite = suite_of(tid)
    if "error" in ref:
        return {"id": tid, "verified": False, "why": f"reference: {ref['error']}"}
    try:
        env = OccEnv(suite.task_files()[tid], cameras=())
    except Exception as e:  # a row of the report
        return {"id": tid, "verified": False, "why": f"occbench: {type(e).__name__}: {e}"}
    smap = suite.state_map(tid, env.model)
    layout = smap.qpos_layout(env.model)
    env.close()
    want = [(occbench_joint_name(j["name"]), j["qposadr"], j["dofadr"]) for j in ref["joints"]]
    width = suite.raw_init_states(tid).shape[1]
    checks = {
        "order": [name for name, *_ in layout] == [name for name, *_ in want],
        "addresses": layout == want,
        "state_size": smap.source_size == ref["state_size"] == width,
        "covered": not smap.unmapped,
    }
    row = {"id": tid, "verified": all(checks.values()), **checks, "joints": len(layout)}
    if not row["verified"]:
        row["why"] = {"occbench": layout, "reference": want, "unmapped": smap.unmapped}
    return row


# -- poses, images, speed ------------------------------------------------------------------


def _positions(env) -> dict[str, list[float]]:
    index = env.scene.index
    return {name: env.data.xpos[inst.root_body].tolist() for name, inst in index.instances.items()}


def _speed(env, steps: int) -> float:
    env.step(NOOP)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(NOOP)
    return steps / (time.perf_counter() - start)


def run_occbench(tid: str, args: argparse.Namespace) -> dict:
    """occbench's side of one task: poses after restore and warm-up, images, speed."""
    from occbench.env import OccEnv

    suite = suite_of(tid)
    path = suite.task_files()[tid]
    options = {"robot_look": args.robot_look} if args.robot_look else {}
    t0 = time.perf_counter()
    env = OccEnv(path, cameras=("agentview", "wrist"), image_size=args.size, **options)
    env.reset(seed=0)
    states = suite.init_states_for(tid, env.model, base=env.get_state())
    build_s = time.perf_counter() - t0
    env.set_state(states[0])
    pos_init = _positions(env)
    for _ in range(args.warmup):
        obs, *_ = env.step(NOOP)
    pos_warm = _positions(env)
    robot = env.scene.robots[0]
    robot_warm = {
        "base": env.data.xpos[env.scene.sim.model.body_name2id(robot.robot_model.root_body)],
        "eef": env.proprio()[:3],
        "qpos": env.data.qpos[robot._ref_joint_pos_indexes],
    }
    images = {"agentview": obs["agentview"], "wrist": obs["wrist"]}
    cams = _speed(env, args.speed_steps)
    fixtures = [d.name for d in env.problem.declarations if d.fixture]
    spread = {name: 1000 * _region_half_diagonal(env.problem, name) for name in fixtures}
    env.close()
    blind = OccEnv(path, cameras=(), **options)
    blind.reset(seed=0)
    blind.set_state(suite.init_states_for(tid, blind.model, base=blind.get_state())[0])
    no_cams = _speed(blind, args.speed_steps * 5)
    blind.close()
    return {
        "pos_init": pos_init, "pos_warm": pos_warm, "images": images, "fixtures": fixtures,
        "fixture_region_half_diag_mm": spread, "robot_warm": robot_warm,
        "steps_per_s_cameras": cams, "steps_per_s_blind": no_cams, "build_s": build_s,
    }


def _region_half_diagonal(problem, name: str) -> float:
    """Half the diagonal of the table region a fixture stands in (0 if it has none)."""
    for pred in problem.init:
        if pred.name == "On" and pred.args and pred.args[0] == name:
            try:
                xmin, ymin, xmax, ymax = problem.region(pred.args[1]).ranges[0]
            except Exception:  # not a table region
                return 0.0
            return 0.5 * float(np.hypot(xmax - xmin, ymax - ymin))
    return 0.0


def _robot_diff(ref: dict | None, occ: dict) -> dict[str, float]:
    """Robot base and end-effector distance (mm) and largest arm-joint difference (rad)."""
    if not ref:
        return {}
    return {
        "robot_base_mm": 1000 * float(np.linalg.norm(np.subtract(ref["base"], occ["base"]))),
        "eef_mm_warm": 1000 * float(np.linalg.norm(np.subtract(ref["eef"], occ["eef"]))),
        "arm_qpos_max_rad_warm": float(np.max(np.abs(np.subtract(ref["qpos"], occ["qpos"])))),
    }


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio of two uint8 images, in dB."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def _max_diff(ref: dict, occ: dict, names: list[str]) -> tuple[float, dict[str, float]]:
    per = {n: float(np.linalg.norm(np.subtract(ref[n], occ[n]))) for n in names if n in ref}
    return (max(per.values()) if per else float("nan")), per


def side_by_side(ref: np.ndarray, occ: np.ndarray, path: Path) -> None:
    """LIBERO | occbench | |difference| x 4, as one PNG."""
    from PIL import Image

    diff = np.clip(np.abs(ref.astype(int) - occ.astype(int)) * 4, 0, 255).astype(np.uint8)
    Image.fromarray(np.concatenate([ref, occ, diff], axis=1)).save(path)


def compare(tasks: list[str], args: argparse.Namespace) -> list[dict]:
    """Poses, images and speed of both envs per task."""
    refs = run_reference(
        reference_job(tasks, "compare", args), args.venv, args.out / "reference.log"
    )
    rows = []
    for tid in tasks:
        ref = refs[tid]
        if "error" in ref:
            rows.append({"id": tid, "error": f"reference: {ref['error']}"})
            print(f"{tid}: reference failed: {ref['error']}", flush=True)
            continue
        try:
            occ = run_occbench(tid, args)
        except Exception as e:  # a row of the report
            rows.append({"id": tid, "error": f"occbench: {type(e).__name__}: {e}"})
            print(f"{tid}: occbench failed: {e}", flush=True)
            continue
        fixtures = set(occ["fixtures"])
        objects = [n for n in ref["pos_init"] if n not in fixtures]
        fixed = [n for n in ref["pos_init"] if n in fixtures]
        ref_view = ref["images"]["agentview"][::-1]  # robosuite's rows are bottom-up
        occ_view, occ_wrist = occ["images"]["agentview"], occ["images"]["wrist"]
        png = args.out / f"{tid.replace('/', '__')}.png"
        side_by_side(ref_view, occ_view, png)
        init_max, init_per = _max_diff(ref["pos_init"], occ["pos_init"], objects)
        warm_max, warm_per = _max_diff(ref["pos_warm"], occ["pos_warm"], objects)
        fix_max, fix_per = _max_diff(ref["pos_warm"], occ["pos_warm"], fixed)
        row = {
            "id": tid,
            "objects_max_mm_init": 1000 * init_max,
            "objects_max_mm_warm": 1000 * warm_max,
            "fixtures_max_mm": 1000 * fix_max,
            "objects_mm_warm": {k: 1000 * v for k, v in warm_per.items()},
            "objects_mm_init": {k: 1000 * v for k, v in init_per.items()},
            "fixtures_mm": {k: 1000 * v for k, v in fix_per.items()},
            "fixtures_max_mm_init": 1000 * _max_diff(ref["pos_init"], occ["pos_init"], fixed)[0],
            "libero_fixtures": args.libero_fixtures,
            **_robot_diff(ref.get("robot_warm"), occ["robot_warm"]),
            "fixture_region_half_diag_mm": {
                k: v for k, v in occ["fixture_region_half_diag_mm"].items() if k in fixed
            },
            "psnr_agentview_db": psnr(ref_view, occ_view),
            "psnr_wrist_db": psnr(ref["images"]["robot0_eye_in_hand"][::-1], occ_wrist),
            "ref_steps_per_s_cameras": ref["steps_per_s_cameras"],
            "occ_steps_per_s_cameras": occ["steps_per_s_cameras"],
            "ref_steps_per_s_blind": ref["steps_per_s_blind"],
            "occ_steps_per_s_blind": occ["steps_per_s_blind"],
            "png": str(png),
        }
        row["speedup_cameras"] = row["occ_steps_per_s_cameras"] / row["ref_steps_per_s_cameras"]
        row["speedup_blind"] = row["occ_steps_per_s_blind"] / row["ref_steps_per_s_blind"]
        rows.append(row)
        print(
            f"{tid}: objects {row['objects_max_mm_init']:.2f} mm after restore, "
            f"{row['objects_max_mm_warm']:.2f} mm after {args.warmup} no-ops "
            f"(fixtures {row['fixtures_max_mm']:.2f} mm, LIBERO's {args.libero_fixtures}; "
            f"robot base {row.get('robot_base_mm', float('nan')):.2f} mm, "
            f"eef {row.get('eef_mm_warm', float('nan')):.2e} mm); "
            f"PSNR {row['psnr_agentview_db']:.1f}/{row['psnr_wrist_db']:.1f} dB; "
            f"steps/s cameras {row['ref_steps_per_s_cameras']:.2f} -> "
            f"{row['occ_steps_per_s_cameras']:.2f} (x{row['speedup_cameras']:.1f}), "
            f"blind {row['ref_steps_per_s_blind']:.1f} -> {row['occ_steps_per_s_blind']:.1f} "
            f"(x{row['speedup_blind']:.2f})",
            flush=True,
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    """Parse flags, run both sides, print one line per task and write report.json."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", help="comma-separated task ids (<suite>/<stem>)")
    p.add_argument("--out", type=Path, default=Path("out/libero_compare"))
    p.add_argument("--venv", type=Path, default=Path("/work/venvs/libero-ref"))
    p.add_argument("--size", type=int, default=128, help="camera size of both envs")
    p.add_argument("--warmup", type=int, default=20, help="no-op steps before the 2nd poses")
    p.add_argument("--speed-steps", type=int, default=20, help="steps timed with cameras")
    p.add_argument("--robot-look", choices=("simple", "mesh"), help="occbench's robot look")
    p.add_argument(
        "--libero-fixtures", choices=("centre", "drawn"), default="centre",
        help="LIBERO's per-reset fixture draw pinned at the region centre, or kept as drawn",
    )
    p.add_argument("--joints", action="store_true", help="verify the joint order only")
    args = p.parse_args(argv)
    if args.tasks:
        tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    else:
        tasks = all_tasks() if args.joints else default_tasks()
    known = set(all_tasks())
    unknown = [t for t in tasks if t not in known]
    if unknown:
        print(f"error: unknown LIBERO tasks: {', '.join(unknown)}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    if args.joints:
        job = reference_job(tasks, "joints", args)
        refs = run_reference(job, args.venv, args.out / "reference.log")
        rows = [check_joints(t, refs[t]) for t in tasks]
        ok = sum(r["verified"] for r in rows)
        for r in rows:
            if not r["verified"]:
                print(f"{r['id']}: NOT verified: {r.get('why')}", flush=True)
        print(f"joint order verified on {ok} of {len(rows)} tasks")
        report = {"mode": "joints", "verified": ok, "tasks": rows}
    else:
        rows = compare(tasks, args)
        report = {
            "mode": "compare", "size": args.size, "warmup": args.warmup,
            "libero_fixtures": args.libero_fixtures, "tasks": rows,
        }
    (args.out / "report.json").write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
