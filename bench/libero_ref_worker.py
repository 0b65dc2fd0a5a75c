"""LIBERO's own env, driven for bench/libero_compare.py (runs in the reference venv only).

    LIBERO_CONFIG_PATH=<venv>/libero-config <venv>/bin/python bench/libero_ref_worker.py JOB.json

JOB.json: {"mode": "joints" | "compare", "tasks": [{"id", "bddl", "init"}], "out": folder,
"size": image size, "warmup": no-op steps, "speed_steps": steps timed per setting,
"fixtures": "centre" | "drawn"}.

LIBERO draws every fixture anew at each reset, uniformly in its BDDL region (1-2 cm wide)
and its yaw range (``MultiRegionRandomSampler`` in ``_reset_internal``, written into the
model's ``body_pos``/``body_quat``: no init state holds it). ``"fixtures": "centre"``
(the default) pins that one draw to the middle of the region and of the yaw range, where
occbench puts fixtures, so what is left is a difference of the two models; ``"drawn"``
leaves LIBERO's draw as it is (the fixture then lies anywhere in its region).
Writes one ``<out>/<n>.json`` per task (and ``<n>.npz`` with images in compare mode), and
prints one JSON line per task. Reads only public LIBERO/robosuite APIs; imports nothing of
occbench (it runs on numpy 1.26, robosuite 1.5.2).
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

NOOP = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0]
CAMERAS = ("agentview", "robot0_eye_in_hand")


def _joints(model) -> list[dict]:
    out = []
    for j in range(model.njnt):
        out.append(
            {
                "name": mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j),
                "type": int(model.jnt_type[j]),
                "qposadr": int(model.jnt_qposadr[j]),
                "dofadr": int(model.jnt_dofadr[j]),
            }
        )
    return out


def _patch_ground_robot() -> None:
    """Let rpent-libero build its floor and living-room scenes on robosuite 1.5.2.

    Its ``OnTheGroundPanda`` has ``default_base = None``, which robosuite 1.5's
    ``robot_base_factory`` cannot look up (``'str' object is not callable``); robosuite
    1.4 read None as "no mount". ``NullMount`` is that: an empty body at zero offset.
    """
    from robosuite.models.bases import BASE_MAPPING, NullMount

    BASE_MAPPING.setdefault(None, NullMount)


def _pin_fixture_draw() -> None:
    """LIBERO's fixture sampler draws the middle of its ranges (objects keep their samplers).

    The fixture samplers are the plain ``MultiRegionRandomSampler`` named
    ``<fixture>_sampler`` that ``BDDLBaseDomain._add_placement_initializer`` makes; movable
    objects use its subclasses. Only the three draws change: x, y and the yaw angle.
    """
    from libero.libero.envs.regions import base_region_sampler as brs

    cls = brs.MultiRegionRandomSampler
    if getattr(cls, "_occbench_pinned", False):
        return
    draw_x, draw_y, draw_quat = cls._sample_x, cls._sample_y, cls._sample_quat

    def is_fixture(self) -> bool:
        return type(self) is cls and self.name.endswith("_sampler")

    def sample_x(self, radius):
        return float(np.mean(self.x_ranges[self.idx])) if is_fixture(self) else draw_x(self, radius)

    def sample_y(self, radius):
        return float(np.mean(self.y_ranges[self.idx])) if is_fixture(self) else draw_y(self, radius)

    def sample_quat(self):
        if not is_fixture(self) or self.rotation is None or np.isscalar(self.rotation):
            return draw_quat(self)
        kept, self.rotation = self.rotation, float(np.mean(self.rotation))
        try:
            return draw_quat(self)
        finally:
            self.rotation = kept

    cls._sample_x, cls._sample_y, cls._sample_quat = sample_x, sample_y, sample_quat
    cls._occbench_pinned = True


def _make(bddl: str, size: int, cameras: bool, fixtures: str = "centre"):
    from libero.libero.envs import OffScreenRenderEnv

    _patch_ground_robot()
    if fixtures == "centre":
        _pin_fixture_draw()

    kwargs = {"bddl_file_name": bddl, "camera_heights": size, "camera_widths": size}
    if not cameras:
        kwargs.update(has_offscreen_renderer=False, use_camera_obs=False)
    return OffScreenRenderEnv(**kwargs)


def _load_init(path: str) -> np.ndarray:
    # the reference side reads the file as LIBERO does; occbench's restricted loader is
    # tested to give the same array
    import io
    import pickle
    import zipfile

    with zipfile.ZipFile(path) as z:
        return pickle.load(io.BytesIO(z.read("archive/data.pkl")))  # noqa: S301


def _positions(env) -> dict[str, list[float]]:
    inner = env.env
    data = inner.sim.data
    return {
        name: data.body_xpos[bid].tolist()
        for name, bid in inner.obj_body_id.items()
        if name in inner.objects_dict or name in inner.fixtures_dict
    }


def _robot(env, obs) -> dict[str, list[float]]:
    """The arm's base body and end effector (robosuite's eef site) in the world, and its qpos."""
    inner = env.env
    model, data = inner.sim.model, inner.sim.data
    robot = inner.robots[0]
    return {
        "base": data.body_xpos[model.body_name2id(robot.robot_model.root_body)].tolist(),
        "eef": np.asarray(obs["robot0_eef_pos"]).tolist(),
        "qpos": data.qpos[robot._ref_joint_pos_indexes].tolist(),
    }


def _fixture_model_pos(env) -> dict[str, list[float]]:
    """Each fixture's body position as the reset wrote it into the model."""
    inner = env.env
    model = inner.sim.model
    return {
        name: model.body_pos[model.body_name2id(obj.root_body)].tolist()
        for name, obj in inner.fixtures_dict.items()
    }


def _speed(env, steps: int) -> float:
    env.step(NOOP)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(NOOP)
    return steps / (time.perf_counter() - start)


def run_task(task: dict, job: dict, index: int) -> dict:
    """One task: joint layout, and in compare mode poses, images and speed."""
    t0 = time.perf_counter()
    size = int(job.get("size", 128))
    fixtures = job.get("fixtures", "centre")
    env = _make(task["bddl"], size, cameras=job["mode"] == "compare", fixtures=fixtures)
    env.reset()
    model = env.sim.model._model
    result = {
        "id": task["id"],
        "nq": int(model.nq),
        "nv": int(model.nv),
        "na": int(model.na),
        "joints": _joints(model),
        "state_size": int(len(env.sim.get_state().flatten())),
        "build_s": time.perf_counter() - t0,
    }
    if job["mode"] == "compare":
        init = _load_init(task["init"])[0]
        obs = env.set_init_state(init)
        result["pos_init"] = _positions(env)
        result["fixture_body_pos"] = _fixture_model_pos(env)
        for _ in range(int(job.get("warmup", 20))):
            obs, _, _, _ = env.step(NOOP)
        result["pos_warm"] = _positions(env)
        result["robot_warm"] = _robot(env, obs)
        images = {c: np.asarray(obs[f"{c}_image"]) for c in CAMERAS}
        steps = int(job.get("speed_steps", 20))
        result["steps_per_s_cameras"] = _speed(env, steps)
        env.close()
        blind = _make(task["bddl"], size, cameras=False, fixtures=fixtures)
        blind.reset()
        blind.set_init_state(init)
        result["steps_per_s_blind"] = _speed(blind, steps * 5)
        blind.close()
        np.savez_compressed(os.path.join(job["out"], f"{index}.npz"), **images)
    else:
        env.close()
    return result


def main() -> int:
    """Run every task of the job, one JSON line each (errors reported, not raised)."""
    job = json.loads(open(sys.argv[1]).read())
    os.makedirs(job["out"], exist_ok=True)
    for i, task in enumerate(job["tasks"]):
        try:
            result = run_task(task, job, i)
        except Exception as e:  # one task's failure is a row of the report
            result = {"id": task["id"], "error": f"{type(e).__name__}: {e}".splitlines()[0]}
            traceback.print_exc(file=sys.stderr)
        with open(os.path.join(job["out"], f"{i}.json"), "w") as f:
            json.dump(result, f)
        print(json.dumps({k: result[k] for k in ("id", "error", "build_s") if k in result}))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
