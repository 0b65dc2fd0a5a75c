"""Two PyBullet builds on CALVIN's scenes: the same physics, the same images?

``record`` builds CALVIN's scenes as occbench does (``occbench.calvin.scene``, from a
``calvin_env`` checkout), drops the blocks on the table, drives the arm and gripper with
``POSITION_CONTROL`` (CALVIN's forces and velocity caps, 8 substeps of 1/240 s an
action), computes IK (CALVIN's nullspace call) each action, and every few actions
renders CALVIN's static camera and occbench's ring, with TinyRenderer and with EGL
(each in its own client and, for EGL, its own process, since the plugin then renders
the whole process). Everything goes into one ``.npz``. ``compare`` prints, per array,
exact equality or the largest difference (and PSNR for images). Run ``record`` under
each interpreter (or with ``PYTHONPATH`` putting the other build's ``pybullet`` first)::

    python tools/compare_pybullet.py record CHECKOUT a.npz
    PYTHONPATH=/tmp/pbwheel python tools/compare_pybullet.py record CHECKOUT b.npz
    python tools/compare_pybullet.py compare a.npz b.npz

Exit status of ``compare``: 0 when every shared array is equal, 1 otherwise, 2 on bad
input.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

ACTIONS, SUBSTEPS, RENDER_EVERY = 60, 8, 6


def _build() -> dict[str, np.ndarray]:
    import importlib.metadata as md

    from occbench.calvin.bullet import bullet

    p = bullet()
    dists = [d for d in ("pybullet", "pybullet-arm64") if _has(md, d)]
    owner = next((d for d in dists if _owns(md, d, p.__file__)), "?")
    return {
        "meta/module": np.array(p.__file__),
        "meta/distribution": np.array(f"{owner}=={md.version(owner)}" if owner != "?" else "?"),
        "meta/numpy_enabled": np.array(bool(p.isNumpyEnabled())),
    }


def _has(md, dist: str) -> bool:
    try:
        md.distribution(dist)
    except md.PackageNotFoundError:
        return False
    return True


def _owns(md, dist: str, module_file: str) -> bool:
    files = md.distribution(dist).files or []
    return any(str(f.locate()) == module_file for f in files if f.name.startswith("pybullet."))


def _episode(checkout: str, scene_name: str, renderer: str, seed: int) -> dict[str, np.ndarray]:
    """One scene, one renderer: states every action, images every RENDER_EVERY actions."""
    from occbench.calvin.cameras import calvin_ring
    from occbench.calvin.scene import CalvinScene, load_setup

    setup = load_setup(checkout, scene_name)
    scene = CalvinScene(setup, renderer=renderer)
    if scene.renderer != renderer:
        raise SystemExit(f"compare_pybullet: {renderer} does not load here (got {scene.renderer})")
    p, cid, robot = scene.p, scene.cid, setup.robot
    rng = np.random.default_rng(seed)
    home = np.array([float(v) for v in robot["initial_joint_positions"]])
    (x0, y0, z0), (x1, y1, _) = setup.scene_cfg["surfaces"]["table"]
    blocks = [[rng.uniform(x0, x1), rng.uniform(y0, y1), z0 + 0.05, 0, 0, rng.uniform(-3, 3)]
              for _ in scene.blocks]  # fmt: skip
    robot_obs = np.zeros(15)
    robot_obs[7:14], robot_obs[6] = home, 0.08
    scene.restore(robot_obs, np.concatenate([np.zeros(len(scene.joints) + len(scene.lights)),
                                             np.ravel(blocks)]))  # fmt: skip
    cams = (setup.static_camera, *calvin_ring(setup.static_camera, setup.robot_base))
    lower = np.array(robot["lower_joint_limits"], dtype=float)
    upper = np.array(robot["upper_joint_limits"], dtype=float)
    out: dict[str, list] = {"robot_obs": [], "scene_obs": [], "bodies": [], "ik": []}
    for a in range(ACTIONS):
        target = np.clip(home + rng.normal(0.0, 0.25, 7), lower, upper)
        finger = 0.04 if (a // 10) % 2 == 0 else 0.0
        for j, t in zip(scene.arm_joints, target, strict=True):
            p.setJointMotorControl2(scene.robot_uid, j, p.POSITION_CONTROL, targetPosition=t,
                                    force=float(robot["max_joint_force"]),
                                    maxVelocity=float(robot["max_velocity"]),
                                    physicsClientId=cid)  # fmt: skip
        for j in scene.gripper_joints:
            p.setJointMotorControl2(scene.robot_uid, j, p.POSITION_CONTROL, targetPosition=finger,
                                    force=float(robot["gripper_force"]), maxVelocity=1,
                                    physicsClientId=cid)  # fmt: skip
        for _ in range(SUBSTEPS):
            p.stepSimulation(physicsClientId=cid)
        r, s = scene.observe()
        out["robot_obs"].append(r)
        out["scene_obs"].append(s)
        out["bodies"].append(_bodies(p, cid))
        goal = np.asarray(r[:3]) + rng.normal(0.0, 0.03, 3)
        orn = p.getQuaternionFromEuler(r[3:6])
        out["ik"].append(p.calculateInverseKinematics(
            scene.robot_uid, int(robot["end_effector_link_id"]), goal, orn,
            lowerLimits=lower.tolist(), upperLimits=upper.tolist(),
            jointRanges=(upper - lower).tolist(), restPoses=home.tolist(), physicsClientId=cid,
        ))  # fmt: skip
        if a % RENDER_EVERY == RENDER_EVERY - 1:
            for cam in cams:
                out.setdefault(f"rgb/{cam.name}", []).append(scene.render(cam))
            w, h, _, depth, seg = p.getCameraImage(
                cams[0].width, cams[0].height, cams[0].view_matrix(),
                cams[0].projection_matrix(), physicsClientId=cid,
            )  # fmt: skip
            out.setdefault("depth/static", []).append(np.asarray(depth, np.float32).reshape(h, w))
            out.setdefault("seg/static", []).append(np.asarray(seg, np.int32).reshape(h, w))
            kinds = f"{type(depth).__name__}/{type(seg).__name__}"  # ndarray with numpy support
            out.setdefault("types/static", []).append(kinds)
    scene.close()
    key = f"{scene_name}/{renderer}"
    return {f"{key}/{k}": np.array(v) for k, v in out.items()}


def _bodies(p, cid: int) -> np.ndarray:
    """Every body's base pose and velocity, then every joint's position and velocity."""
    vals: list[float] = []
    for b in range(p.getNumBodies(physicsClientId=cid)):
        uid = p.getBodyUniqueId(b, physicsClientId=cid)
        pos, orn = p.getBasePositionAndOrientation(uid, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(uid, physicsClientId=cid)
        vals += [*pos, *orn, *lin, *ang]
        for j in range(p.getNumJoints(uid, physicsClientId=cid)):
            vals += p.getJointState(uid, j, physicsClientId=cid)[:2]
    return np.array(vals)


def record(checkout: str, out: Path, scenes: list[str], renderers: list[str]) -> None:
    """Each scene and renderer in its own child process (EGL takes over a process)."""
    arrays = _build()
    for scene in scenes:
        for renderer in renderers:
            part = out.with_suffix(f".{scene}.{renderer}.npz")
            cmd = [sys.executable, __file__, "_one", checkout, str(part), scene, renderer]
            subprocess.run(cmd, check=True)
            with np.load(part) as z:
                arrays.update({k: z[k] for k in z.files})
            part.unlink()
    tmp = out.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(out)
    print(f"{out}: {arrays['meta/distribution']} numpy={arrays['meta/numpy_enabled']}, "
          f"{len(arrays)} arrays")  # fmt: skip


def compare(a: Path, b: Path) -> int:
    """Print each shared array's difference; 0 when all are equal."""
    za, zb = np.load(a), np.load(b)
    differ = 0
    for k in sorted(set(za.files) & set(zb.files)):
        x, y = za[k], zb[k]
        if k.startswith("meta/"):
            print(f"{k}: {x} | {y}")
            continue
        if x.shape != y.shape:
            print(f"{k}: shapes differ {x.shape} {y.shape}")
            differ += 1
            continue
        if np.array_equal(x, y):
            print(f"{k}: equal {x.shape}")
            continue
        differ += 1
        if x.dtype.kind in "US":
            print(f"{k}: differ: {np.unique(x)} | {np.unique(y)}")
            continue
        d = np.abs(x.astype(np.float64) - y.astype(np.float64))
        line = f"{k}: differ, max abs {d.max():.3g}, {np.count_nonzero(d)} of {d.size} values"
        if x.dtype == np.uint8:
            mse = float(np.mean(d**2))
            line += f", PSNR {10 * np.log10(255**2 / mse):.1f} dB"
        print(line)
    for k in sorted(set(za.files) ^ set(zb.files)):
        print(f"{k}: only in {a if k in za.files else b}")
    return 1 if differ else 0


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module doc)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="record this interpreter's pybullet")
    r.add_argument("checkout", help="a calvin_env checkout")
    r.add_argument("out", type=Path, help="the .npz to write")
    r.add_argument("--scenes", default="A,D", help="comma-separated, of A B C D (default A,D)")
    r.add_argument("--renderers", default="tiny,egl", help="tiny and/or egl (default both)")
    c = sub.add_parser("compare", help="compare two recordings")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    one = sub.add_parser("_one")  # internal: one scene and renderer, in a child process
    for name in ("checkout", "out", "scene", "renderer"):
        one.add_argument(name)
    args = ap.parse_args(argv)
    if args.cmd == "_one":
        seed = sum(map(ord, args.scene))
        np.savez(args.out, **_episode(args.checkout, args.scene, args.renderer, seed))
        return 0
    if args.cmd == "compare":
        for f in (args.a, args.b):
            if not f.is_file():
                print(f"compare_pybullet: {f} does not exist", file=sys.stderr)
                return 2
        return compare(args.a, args.b)
    if not Path(args.checkout, "conf").is_dir():
        print(f"compare_pybullet: {args.checkout} is not a calvin_env checkout", file=sys.stderr)
        return 2
    record(args.checkout, args.out, args.scenes.split(","), args.renderers.split(","))
    return 0


if __name__ == "__main__":
    sys.exit(main())
