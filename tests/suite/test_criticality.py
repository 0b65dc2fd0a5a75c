"""The criticality certificate: the cue's spread, the cue-blind expert, the bounds.

Values are checked against what MuJoCo says directly (geom centres, quaternions), not
against the module's own readers.
"""

import math

import mujoco
import numpy as np
import pytest

from occbench.env import OccEnv
from occbench.protocol import WARMUP_ACTION, EpisodeContext
from occbench.scene import cue
from occbench.scene.view import SceneView
from occbench.scene.visibility import resolve_target
from occbench.suite import criticality as cr


def test_bounds_hold_at_their_values_and_fail_one_episode_beyond():
    def crit(expert, blind, replay):
        c = cr.Criticality("t", "cue", 30.0, 0.0, 20)
        c.successes = {"expert": expert, "cue_blind": blind, "replay_blind": replay}
        return c

    assert crit(18, 5, 4).passed  # 0.90, 0.25, 0.20: each at its bound
    assert not crit(17, 5, 4).passed and crit(17, 5, 4).checks()["expert"]["ok"] is False
    assert not crit(18, 6, 4).passed and crit(18, 6, 4).checks()["cue_blind"]["ok"] is False
    assert not crit(18, 5, 5).passed and crit(18, 5, 5).checks()["replay_blind"]["ok"] is False
    doc = crit(19, 2, 1).as_json()
    assert (doc["expert"], doc["cue_blind"], doc["replay_blind"]) == (0.95, 0.1, 0.05)
    assert doc["cue_spread_cm"] == 30.0 and doc["passed"] is True
    assert doc["policies"]["cue_blind"] == {"policy": "scripted", "policy_args": {"cue": "mean"}}
    assert doc["policies"]["replay_blind"] == {"policy": "replay", "policy_args": {"shift": "1"}}


def test_yaw_range_is_the_smallest_arc_across_the_seam():
    deg = math.radians
    assert cue.yaw_range([deg(179), deg(-179)]) == pytest.approx(deg(2))
    assert cue.yaw_range([deg(-30), deg(0), deg(45)]) == pytest.approx(deg(75))
    assert cue.yaw_range([deg(10)]) == 0.0
    poses = [cue.CuePose(np.array(p), np.zeros(3), y) for p, y in
             [((0, 0, 0), 0.0), ((0.3, 0.4, 0), 0.0), ((0.1, 0.1, 0), deg(20))]]  # fmt: skip
    s = cue.spread(poses)
    assert (s.cm, s.deg, s.states) == (50.0, 20.0, 3)
    mean = cue.mean_pose([poses[0], cue.CuePose(np.zeros(3), np.ones(3), deg(170)),
                          cue.CuePose(np.zeros(3), np.ones(3), deg(-170))])  # fmt: skip
    assert abs(mean.yaw) == pytest.approx(math.pi)  # 0, 170 and -170 degrees average to 180


def _direct(env, states, geoms, root):
    """Cue positions (mean geom centre) and yaws (from the root's quaternion), read raw."""
    pos, yaw = [], []
    for s in states:
        env.set_state(s)
        pos.append(np.array([env.data.geom_xpos[g] for g in geoms]).mean(axis=0))
        w, x, y, z = env.data.xquat[root]
        yaw.append(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    return np.array(pos), np.array(yaw)


@pytest.mark.parametrize("task", ["scene2_bowl", "scene8_moka"])
def test_spread_from_the_stored_init_states_matches_mujoco(task):
    env = OccEnv(task, cameras=())
    try:
        states = env.load_init_states()
        c = env.problem.critical_cue
        geoms = resolve_target(env.model, env.scene.index, c.instance, c.part).geoms
        root = env.scene.index.instance(c.instance).root_body
        pos, yaw = _direct(env, states, geoms, root)
        far = max(np.linalg.norm(a - b) for a in pos for b in pos)
        got = cr.cue_spread(task)[1]
        assert got.states == len(states) == 50
        assert got.cm == pytest.approx(far * 100, abs=0.01)
        wrapped = np.degrees(np.ptp(np.unwrap(np.sort(yaw))))
        assert got.deg == pytest.approx(min(wrapped, 360 - wrapped), abs=0.01)
    finally:
        env.close()


def _paired(env, make, task, moved, steps):
    """One episode from init state 0 acted by a policy that sees the plate where it is,
    beside a twin that sees the same simulation with the plate at ``moved``: both actions."""
    env.reset(options={"init_state": 0})
    for _ in range(10):
        obs, *_ = env.step(WARMUP_ACTION)
    plate = env.scene.index.instance("plate_1").free_qpos
    mirror = mujoco.MjData(env.model)

    def sync():
        mujoco.mj_copyData(mirror, env.model, env.data)
        mirror.qpos[plate : plate + 2] = moved
        mujoco.mj_kinematics(env.model, mirror)

    sync()
    here, there = make(), make()
    view = env.scene_view()
    here.reset(EpisodeContext(task, env.problem, view))
    there.reset(EpisodeContext(task, env.problem, SceneView(view.index, env.model, mirror,
                                                            view.eef_site)))  # fmt: skip
    out = []
    for _ in range(steps):
        sync()
        a, b = np.atleast_2d(here.act(obs))[0], np.atleast_2d(there.act(obs))[0]
        out.append((a.copy(), b.copy()))
        obs, *_ = env.step(np.clip(a, -1, 1))
    return np.array(out)


def test_moving_only_the_cue_changes_the_sighted_expert_not_the_blind_one():
    """The same simulation read with the plate in two places (init state 0's and 6 cm off):
    the expert that reads the cue acts differently, the one that reads its mean place acts
    the same, action for action."""
    from occbench.policies.scripted import ScriptedPolicy

    task = "scene2_bowl"
    env = OccEnv(task, cameras=())
    try:
        env.reset(options={"init_state": 0})
        plate = env.scene.index.instance("plate_1").free_qpos
        moved = env.data.qpos[plate : plate + 2] + (-0.06, 0.0)
        sighted = _paired(env, ScriptedPolicy, task, moved, 200)
        blind = _paired(env, lambda: ScriptedPolicy(ScriptedPolicy.Config(cue="mean")), task,
                        moved, 200)  # fmt: skip
    finally:
        env.close()
    assert np.abs(sighted[:, 0] - sighted[:, 1]).max() > 0.05
    np.testing.assert_allclose(blind[:, 0], blind[:, 1], atol=1e-6)  # rounding of the shift
    assert np.abs(blind[:, 0] - sighted[:, 0]).max() > 0.05  # and it is not the sighted expert


def test_cue_shift_moves_the_cue_instance_only():
    env = OccEnv("scene2_bowl", cameras=())
    try:
        env.reset(options={"init_state": 0})
        index, problem = env.scene.index, env.problem
        start = cue.pose_now(env.model, env.data, index, problem)
        target = cue.CuePose(start.position + [0.1, -0.05, 0], start.root + [0.1, -0.05, 0],
                             start.yaw + math.pi / 2)  # fmt: skip
        shift = cue.CueShift(env.model, env.data, index, problem, start, target)
        plate = index.instance("plate_1")
        bowl = index.instance("akita_black_bowl_1")
        got = shift.data.xpos[plate.root_body]
        np.testing.assert_allclose(got, target.root, atol=1e-12)
        turned = shift.data.xmat[plate.root_body].reshape(3, 3)
        live = env.data.xmat[plate.root_body].reshape(3, 3)
        np.testing.assert_allclose(turned, np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]) @ live,
                                   atol=1e-12)  # fmt: skip
        bowl_at = shift.data.xpos[bowl.root_body]
        np.testing.assert_array_equal(bowl_at, env.data.xpos[bowl.root_body])
        np.testing.assert_array_equal(shift.data.site_xpos, np.where(
            np.isin(env.model.site_bodyid, plate.bodies)[:, None], shift.data.site_xpos,
            env.data.site_xpos))  # fmt: skip
    finally:
        env.close()


def test_unknown_cue_mode_is_refused():
    from occbench.policies import registry

    with pytest.raises(registry.PolicyError, match="cue='median' is not one of sighted, mean"):
        registry.build("scripted", {"cue": "median"})
    with pytest.raises(registry.PolicyError, match="path= or shift=, not both"):
        registry.build("replay", {"shift": "1", "path": "x.npy"})


def test_replay_blind_plays_the_experts_actions_from_the_next_init_state():
    from occbench.policies.replay import ReplayPolicy
    from occbench.policies.scripted import ScriptedPolicy

    task = "scene2_bowl"
    env = OccEnv(task, cameras=())
    try:
        states = env.load_init_states()
        env.reset(options={"init_state": states[4]})
        for _ in range(10):
            obs, *_ = env.step(WARMUP_ACTION)
        policy = ScriptedPolicy()
        policy.reset(EpisodeContext(task, env.problem, env.scene_view(), init_index=4))
        expert = []
        for _ in range(100):
            expert.append(np.atleast_2d(policy.act(obs))[0].copy())
            obs, *_ = env.step(np.clip(expert[-1], -1, 1))
        expert = np.array(expert)
        replay = ReplayPolicy(ReplayPolicy.Config(shift=1))
        assert replay.needs.privileged is True
        replay.reset(EpisodeContext(task, env.problem, None, init_index=3))
        played = np.array([replay.act({}) for _ in range(100)])
    finally:
        env.close()
    np.testing.assert_allclose(played, np.clip(expert, -1, 1), atol=1e-12)


@pytest.mark.slow
def test_certify_criticality_json_scores_the_three_through_the_runner(tmp_path, capsys):
    import json

    from occbench import cli

    runs = tmp_path / "runs"
    code = cli.main(["certify", "scene2_bowl", "--states", "2", "--every", "16", "--criticality",
                     "--runs", str(runs), "--json"])  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    k = doc["tasks"]["scene2_bowl"]["criticality"]
    assert k["states"] == 2 and k["cue"] == "plate_1"
    assert k["cue_spread_cm"] == cr.cue_spread("scene2_bowl", 2)[1].cm
    for name in ("expert", "cue_blind", "replay_blind"):
        records = [json.loads(line) for line in
                   (runs / "scene2_bowl" / name / "episodes.jsonl").read_text().splitlines()]
        assert sorted(r["init_index"] for r in records) == [0, 1]
        assert k[name] == sum(r["success"] for r in records) / 2
        run = json.loads((runs / "scene2_bowl" / name / "run.json").read_text())
        assert run["manifest"]["policy"]["options"] == cr.POLICIES[name][1]
    assert k["expert"] == 1.0  # the sighted expert solves both
    assert code == (0 if k["passed"] and doc["tasks"]["scene2_bowl"]["passed"] else 1)


def _board_run(tmp_path, policy="scripted", args=None, edit=None):
    """A run folder made of the lite board's committed expert run (its manifest and
    records), with the settings a run.json carries."""
    import json

    from occbench.eval import leaderboard

    sub_dir = leaderboard.look_root("occlusion-lite") / "submissions"
    sub = json.loads((sub_dir / "scripted-expert-privileged.json").read_text())
    records = (sub_dir / "scripted-expert-privileged.episodes.jsonl").read_text()
    if edit:
        edit(sub["manifest"])
    run = tmp_path / "run"
    run.mkdir()
    settings = {"policy": policy, "policy_args": args or {}, "tasks": sub["tasks"]}
    (run / "run.json").write_text(json.dumps({"settings": settings, "manifest": sub["manifest"]}))
    (run / "episodes.jsonl").write_text(records)
    return run, [json.loads(line) for line in records.splitlines()]


def test_rates_are_read_from_a_finished_run_of_the_same_policy_on_todays_task(tmp_path):
    run, records = _board_run(tmp_path)
    lost = [r["init_index"] for r in records if r["task"] == "scene1_bowl" and not r["success"]]
    assert lost  # the board's expert loses some of scene1_bowl's init states
    n = max(lost) + 1
    want = n - len(lost)
    assert cr.successes_in_run(run, "scene1_bowl", "expert", n) == want
    assert cr.successes_in_run(run, "scene1_bowl", "expert", min(lost)) == min(lost)
    # another rate's policy, or a task the run did not score: not this run's to give
    assert cr.successes_in_run(run, "scene1_bowl", "cue_blind", n) is None
    assert cr.successes_in_run(run, "occlusion/scene1_bowl", "expert", n) is None


def test_a_run_scored_on_other_init_states_or_short_of_episodes_is_refused(tmp_path):
    def edit(manifest):
        manifest["init_state_sha256"]["scene2_bowl"] = "0" * 64

    run, _ = _board_run(tmp_path, edit=edit)
    with pytest.raises(cr.CriticalityError, match="another init states than today's"):
        cr.successes_in_run(run, "scene2_bowl", "expert", 10)
    assert cr.successes_in_run(run, "scene7_mug", "expert", 50) >= 45  # the others still count
    with pytest.raises(cr.CriticalityError, match=r"no episode from init state\(s\) \[50, 51\]"):
        cr.successes_in_run(run, "scene7_mug", "expert", 52)


def test_criticality_only_reads_all_three_rates_from_scored_runs(tmp_path, capsys):
    """``certify --criticality-only --scored ...``: no occlusion measurement, nothing scored
    anew; each rate is its own run's successes on the first init states."""
    import json

    from occbench import cli

    runs = {}
    for name, (policy, args) in cr.POLICIES.items():
        (tmp_path / name).mkdir()
        runs[name], records = _board_run(tmp_path / name, policy, args)
    n = 4
    want = sum(r["success"] for r in records if r["task"] == "scene1_bowl" and r["init_index"] < n)
    scored = [a for r in runs.values() for a in ("--scored", str(r))]
    code = cli.main(["certify", "scene1_bowl", "--criticality-only", "--states", str(n),
                     "--json", *scored])  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    task = doc["tasks"]["scene1_bowl"]
    assert set(task) == {"criticality"}  # no occlusion certificate measured
    k = task["criticality"]
    assert k["successes"] == {name: want for name in cr.POLICIES}
    assert k["states"] == n
    # the blind rates read the expert's records here, so they fail their bounds
    assert not k["passed"] and code == 1


def test_a_stale_scored_run_is_passed_over_when_another_gives_the_rate(tmp_path):
    """An older whole-suite run beside a newer run of the task: the newer one counts; the
    older one's refusal stands only when no run gives the rate."""

    def edit(manifest):
        manifest["init_state_sha256"]["scene2_bowl"] = "0" * 64

    (tmp_path / "old").mkdir()
    (tmp_path / "new").mkdir()
    old, _ = _board_run(tmp_path / "old", edit=edit)
    new, records = _board_run(tmp_path / "new")
    want = sum(r["success"] for r in records if r["task"] == "scene2_bowl" and r["init_index"] < 6)
    assert cr._scored_rate((old, new), "scene2_bowl", "expert", 6) == (new, want)
    assert cr._scored_rate((new, old), "scene2_bowl", "expert", 6) == (new, want)
    assert cr._scored_rate((old,), "scene2_bowl", "cue_blind", 6) is None  # another policy
    with pytest.raises(cr.CriticalityError, match="another init states than today's"):
        cr._scored_rate((old,), "scene2_bowl", "expert", 6)
