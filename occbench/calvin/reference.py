"""CALVIN's own env, run from a checkout: small CALVIN-format splits and reference renders.

This is the only module of occbench that imports ``calvin_env``, and only in a child
process, so occbench itself never needs its requirements. That child needs them: the
``calvin-ref`` extra (hydra-core, hydra-colorlog, omegaconf, gym, numpy-quaternion,
gitpython) beside the ``calvin`` extra. Four commands, run with the checkout on
``PYTHONPATH`` (``run_child`` does it):

    python -m occbench.calvin.reference make-split CHECKOUT OUT --scene D --episodes 3 ...
    python -m occbench.calvin.reference record CHECKOUT REC --scene D --renderer egl ...
    python -m occbench.calvin.reference render-recording CHECKOUT REC SPLIT
    python -m occbench.calvin.reference render CHECKOUT SPLIT OUT.npz --scene D ...

``record`` and ``render-recording`` make a split the way CALVIN's datasets are made: its
``DataRecorder`` pickles the full PyBullet state of every step, then its
``datarenderer.py`` (unchanged, run as a script) restores each, steps once and renders.

``make-split`` records a few episodes of scripted random actions with
``PlayTableSimEnv.step`` (CALVIN's physics, IK and cameras) in CALVIN's format:
frame files, ``ep_start_end_ids.npy``, language annotations, ``scene_info.npy`` and,
for one scene, ``.hydra/merged_config.yaml`` (the composed config, as CALVIN's
``datarenderer.py`` saves it).
``render`` restores frames the way CALVIN documents it (``scene.reset(scene_obs)``
then ``robot.reset(robot_obs)``, no step), renders the static camera and any extra
cameras with ``calvin_env``'s ``StaticCamera`` and reads the observations back.

``calvin_env`` logs its git commit, so the checkout must be a git repository;
``git_copy`` makes one from a plain folder. The env is built from the checkout's
``conf/env/play_table_env.yaml``; that file is not in every snapshot (CALVIN's
``.gitignore`` drops ``env/`` folders), so where it is missing its upstream values
(``bullet_time_step`` 240, ``control_freq`` 30) are registered with hydra instead.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

FIRST_FRAME = 1000
"""CALVIN's frame numbers need not start at 0; generated splits start here, with gaps."""


def git_copy(checkout: str | Path, dest: str | Path) -> Path:
    """``checkout`` as a git repository: itself when it is one, else a committed copy in
    ``dest`` (the copy is reused when it is already there)."""
    src = Path(checkout)
    if (src / ".git").exists():
        return src
    repo = Path(dest) / "calvin_env"
    if (repo / ".git").is_dir():
        return repo
    tmp = Path(tempfile.mkdtemp(dir=dest, prefix=".calvin_env."))
    shutil.copytree(src, tmp / "calvin_env")
    for root, dirs, files in os.walk(tmp):
        for name in dirs + files:
            os.chmod(Path(root) / name, 0o755 if name in dirs else 0o644)
    git = ["git", "-c", "user.name=occbench", "-c", "user.email=occbench@localhost"]
    cwd = tmp / "calvin_env"
    for args in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", "snapshot"]):
        subprocess.run([*git, *args], cwd=cwd, check=True, capture_output=True)
    os.replace(cwd, repo)
    shutil.rmtree(tmp, ignore_errors=True)
    return repo


def run_child(checkout: Path, *args: str, python: str = sys.executable, timeout: float = 600):
    """Run this module's command line in a child with ``checkout`` importable; its output."""
    env = dict(os.environ)
    here = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([str(checkout), here, env.get("PYTHONPATH", "")])
    with tempfile.TemporaryDirectory() as cwd:  # a cwd holding calvin_env/ would shadow it
        done = subprocess.run(
            [python, "-m", "occbench.calvin.reference", *args],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    if done.returncode != 0:
        raise RuntimeError(f"calvin_env child failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return done.stdout


ENV_CONFIG = {
    "_target_": "calvin_env.envs.play_table_env.PlayTableSimEnv",
    "_recursive_": False,
    "cameras": "${cameras}",
    "seed": 0,
    "bullet_time_step": 240.0,
    "use_vr": False,
    "show_gui": False,
    "robot_cfg": "${robot}",
    "scene_cfg": "${scene}",
    "use_scene_info": False,
    "use_egl": True,
    "control_freq": 30,
}
"""CALVIN's ``conf/env/play_table_env.yaml``, used when the checkout lacks it."""


def compose_config(
    checkout: Path, scene: str, seed: int = 0, cameras: str = "static_and_gripper", *more: str
) -> Any:
    """CALVIN's data-collection config for ``calvin_scene_<scene>`` with ``cameras``,
    composed by hydra as CALVIN's own scripts compose it (``more``: further overrides)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.config_store import ConfigStore

    if not (checkout / "conf" / "env" / "play_table_env.yaml").is_file():
        ConfigStore.instance().store(group="env", name="play_table_env", node=ENV_CONFIG)
    overrides = [f"scene=calvin_scene_{scene}", f"cameras={cameras}", f"seed={seed}", *more]
    with initialize_config_dir(config_dir=str(checkout / "conf"), version_base=None):
        return compose("config_data_collection", overrides=overrides)


def make_env(checkout: Path, scene: str, renderer: str, seed: int = 0) -> Any:
    """``PlayTableSimEnv`` for ``calvin_scene_<scene>`` (``compose_config``), instantiated
    as CALVIN's own scripts do it."""
    from hydra.utils import instantiate

    cfg = compose_config(checkout, scene, seed)
    return instantiate(
        cfg.env, show_gui=False, use_vr=False, use_scene_info=True, use_egl=renderer == "egl"
    )


def close(env: Any) -> None:
    """Disconnect an env once: its ``__del__`` closes it again, which would disconnect the
    next env's client (PyBullet reuses client ids)."""
    env.close()
    env.ownsPhysicsClient = False


def _random_scene(env: Any, rng: np.random.Generator) -> np.ndarray:
    """A reset scene with its drawer, slider, button and switch moved and lights set."""
    p, cid = env.p, env.cid
    obs = env.reset()
    scene = obs["scene_obs"].copy()
    parts = [*env.scene.doors, *env.scene.buttons, *env.scene.switches]
    for k, part in enumerate(parts):
        lo, hi = p.getJointInfo(part.uid, part.joint_index, physicsClientId=cid)[8:10]
        scene[k] = rng.uniform(lo, hi)
    for k in range(len(env.scene.lights)):
        scene[len(parts) + k] = float(rng.integers(0, 2))
    robot = obs["robot_obs"].copy()
    robot[7:14] += rng.normal(0.0, 0.05, 7)
    return env.reset(robot_obs=robot, scene_obs=scene)


def make_split(
    checkout: Path,
    out: Path,
    scene: str,
    episodes: int,
    length: int,
    seed: int,
    renderer: str,
) -> dict[str, Any]:
    """Record ``episodes`` episodes of ``length`` frames per scene into ``out``, in CALVIN's
    format. ``scene``: one scene (``D``) or several (``A,D``), recorded one after the other
    as CALVIN's mixed splits are (``scene_info.npy`` gives each scene's frame range)."""
    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    ids, windows, anns = [], [], []
    scene_info = {}
    frame = FIRST_FRAME
    for name in scene.split(","):
        env = make_env(checkout, name, renderer, seed)
        first = frame
        for _ in range(episodes):
            e = len(ids)
            obs = _random_scene(env, rng)
            start = frame
            rel = np.zeros(6)
            gripper = 1
            for _t in range(length):
                rel = np.clip(0.6 * rel + rng.normal(0.0, 0.6, 6), -1.0, 1.0)
                if rng.random() < 0.2:
                    gripper = -gripper
                rel_action = np.array([*rel, gripper], dtype=np.float64)
                nxt, _, _, _ = env.step(rel_action)
                robot = env.robot
                action = np.array([*robot.target_pos, *robot.target_orn, gripper], dtype=np.float64)
                np.savez(
                    out / f"episode_{frame:07d}.npz",
                    actions=action,
                    rel_actions=rel_action,
                    robot_obs=obs["robot_obs"],
                    scene_obs=obs["scene_obs"],
                    rgb_static=obs["rgb_obs"]["rgb_static"],
                    rgb_gripper=obs["rgb_obs"]["rgb_gripper"],
                    depth_static=obs["depth_obs"]["depth_static"],
                    depth_gripper=obs["depth_obs"]["depth_gripper"],
                )
                obs = nxt
                frame += 1
            ids.append((start, frame - 1))
            half = max(1, length // 2)
            windows.append((start, start + half - 1))
            anns.append(f"episode {e}: push the block")
            windows.append((start + half // 2, frame - 2))  # overlaps the first; the last
            # frame of the episode is left without an instruction
            anns.append(f"episode {e}: open the drawer")
            frame += 5  # CALVIN's frame numbers have gaps between episodes
        scene_info[f"calvin_scene_{name}"] = [first, frame - 1]
        close(env)
    np.save(out / "ep_start_end_ids.npy", np.array(ids, dtype=np.int64))
    (out / "lang_annotations").mkdir(exist_ok=True)
    lang = {
        "language": {"ann": anns, "task": ["push"] * len(anns), "emb": np.zeros((len(anns), 4))},
        "info": {"episodes": [], "indx": windows},
    }
    np.save(out / "lang_annotations" / "auto_lang_ann.npy", lang, allow_pickle=True)
    np.save(out / "scene_info.npy", scene_info, allow_pickle=True)
    if "," not in scene:  # CALVIN's datarenderer saves the recording's config beside the frames
        from omegaconf import OmegaConf

        (out / ".hydra").mkdir(exist_ok=True)
        use_egl = f"env.use_egl={'true' if renderer == 'egl' else 'false'}"
        cfg = compose_config(checkout, scene, seed, "static_and_gripper", use_egl)
        OmegaConf.save(cfg, out / ".hydra" / "merged_config.yaml")
    return {"episodes": ids, "windows": windows, "scenes": scene_info, "renderer": renderer}


def record(
    checkout: Path, out: Path, scene: str, episodes: int, length: int, seed: int, renderer: str
) -> dict[str, Any]:
    """Record ``episodes`` episodes of ``length`` steps of scripted random actions into
    ``out`` as CALVIN's VR data collection does (``vrdatacollector.py``): ``PlayTableSimEnv``
    stepped, CALVIN's own ``DataRecorder`` pickling every step's full PyBullet state, the
    last step of an episode marked done, and the composed config in ``.hydra/config.yaml``
    (as hydra saves it). ``renderer`` goes into that config (``env.use_egl``): it is what
    ``datarenderer.py`` will render with."""
    from calvin_env.io_utils.data_recorder import DataRecorder
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    out.mkdir(parents=True, exist_ok=True)
    use_egl = "true" if renderer == "egl" else "false"
    overrides = ("use_vr=false", f"env.use_egl={use_egl}", "env.use_scene_info=true")
    cfg = compose_config(checkout, scene, seed, "no_cameras", *overrides)
    (out / ".hydra").mkdir(exist_ok=True)
    OmegaConf.save(cfg, out / ".hydra" / "config.yaml")
    env = instantiate(cfg.env, show_gui=False, use_vr=False)
    rng = np.random.default_rng(seed)
    here = os.getcwd()
    os.chdir(out)  # DataRecorder writes its pickles into the working directory
    recorder = DataRecorder(env, 1e9, False)  # every step recorded (no wall-clock pacing)
    try:
        for _ in range(episodes):
            _random_scene(env, rng)
            rel, gripper = np.zeros(6), 1
            for t in range(length):
                rel = np.clip(0.6 * rel + rng.normal(0.0, 0.6, 6), -1.0, 1.0)
                if rng.random() < 0.2:
                    gripper = -gripper
                obs, _, _, info = env.step(np.array([*rel, gripper], dtype=np.float64))
                recorder.step([], obs, t == length - 1, info)
    finally:
        recorder.close()
        os.chdir(here)
        close(env)
    return {"frames": episodes * length, "renderer": renderer}


def render_recording(checkout: Path, recording: Path, out: Path, processes: int) -> None:
    """Render a recording into a CALVIN split with CALVIN's own ``datarenderer.py``, run as
    its users run it (the script, its hydra config ``config_rendering``), with the static
    and gripper cameras."""
    out.mkdir(parents=True, exist_ok=True)
    subprocess.run(
        [
            sys.executable,
            str(checkout / "calvin_env" / "datarenderer.py"),
            f"load_dir={recording.resolve()}",
            f"save_dir={out.resolve()}",
            f"hydra.run.dir={out.resolve()}",
            "cameras=static_and_gripper",
            f"processes={processes}",
        ],
        cwd=out,
        check=True,
    )


def render(
    checkout: Path,
    split: Path,
    out: Path,
    scene: str,
    renderer: str,
    frames: list[int],
    cameras: list[dict[str, Any]],
) -> None:
    """Restore ``frames`` in CALVIN's env, render its static camera and ``cameras``."""
    from calvin_env.camera.static_camera import StaticCamera

    env = make_env(checkout, scene, renderer)
    env.reset()
    static = next(c for c in env.cameras if c.name == "static")
    extra = [
        StaticCamera(
            c["fov"],
            c["width"] / c["height"],
            c["near"],
            c["far"],
            c["width"],
            c["height"],
            c["look_at"],
            c["look_from"],
            c["up"],
            env.cid,
            c["name"],
        )
        for c in cameras
    ]
    if renderer == "egl":  # the first two EGL renders of a process have no shadows
        static.render()
        static.render()
    result: dict[str, list[Any]] = {"static": [], "robot_obs": [], "scene_obs": []}
    result.update({c.name: [] for c in extra})
    for f in frames:
        with np.load(split / f"episode_{f:07d}.npz") as z:
            robot_obs, scene_obs = z["robot_obs"], z["scene_obs"]
        env.scene.reset(scene_obs)
        env.robot.reset(robot_obs)
        result["static"].append(static.render()[0])
        for cam in extra:
            result[cam.name].append(cam.render()[0])
        state = env.get_state_obs()
        result["robot_obs"].append(state["robot_obs"])
        result["scene_obs"].append(state["scene_obs"])
    np.savez(out, frames=np.array(frames), **{k: np.stack(v) for k, v in result.items()})
    close(env)


def main(argv: list[str] | None = None) -> int:
    """The two commands (see the module doc)."""
    ap = argparse.ArgumentParser(prog="python -m occbench.calvin.reference")
    sub = ap.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("make-split")
    m.add_argument("checkout", type=Path)
    m.add_argument("out", type=Path)
    m.add_argument("--scene", default="D")
    m.add_argument("--episodes", type=int, default=3)
    m.add_argument("--length", type=int, default=12)
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--renderer", choices=("tiny", "egl"), default="tiny")
    rec = sub.add_parser("record")
    rec.add_argument("checkout", type=Path)
    rec.add_argument("out", type=Path)
    rec.add_argument("--scene", default="D")
    rec.add_argument("--episodes", type=int, default=2)
    rec.add_argument("--length", type=int, default=12)
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--renderer", choices=("tiny", "egl"), default="tiny")
    rs = sub.add_parser("render-recording")
    rs.add_argument("checkout", type=Path)
    rs.add_argument("recording", type=Path)
    rs.add_argument("out", type=Path)
    rs.add_argument("--processes", type=int, default=1)
    r = sub.add_parser("render")
    r.add_argument("checkout", type=Path)
    r.add_argument("split", type=Path)
    r.add_argument("out", type=Path)
    r.add_argument("--scene", default="D")
    r.add_argument("--renderer", choices=("tiny", "egl"), default="tiny")
    r.add_argument("--frames", required=True, help="comma-separated CALVIN frame numbers")
    r.add_argument("--cameras", default="[]", help="JSON list of extra cameras")
    args = ap.parse_args(argv)
    if args.cmd == "record":
        info = record(
            args.checkout,
            args.out,
            args.scene,
            args.episodes,
            args.length,
            args.seed,
            args.renderer,
        )
        print(json.dumps(info))
    elif args.cmd == "render-recording":
        render_recording(args.checkout, args.recording, args.out, args.processes)
    elif args.cmd == "make-split":
        info = make_split(
            args.checkout,
            args.out,
            args.scene,
            args.episodes,
            args.length,
            args.seed,
            args.renderer,
        )
        print(json.dumps(info))
    else:
        frames = [int(f) for f in args.frames.split(",") if f]
        render(
            args.checkout,
            args.split,
            args.out,
            args.scene,
            args.renderer,
            frames,
            json.loads(args.cameras),
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
