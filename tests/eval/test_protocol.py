"""The evaluation protocol, asserted per episode against values computed here by hand (issue 18).

A run of 7 episodes on a copy of scene2_bowl that keeps only 3 init states, seeded 11,
through ``occbench score`` (spawned workers, as users run it): each episode must start
from init state ``i % 3`` with seed ``11 + i``; the policy's first observation must be
the one of an env restored here to that state and stepped by hand through exactly the
10 warm-up no-ops; a chunk of 3 actions must run open loop (one ``act`` per 3 steps,
in order); the record's keys must be the documented ones.
"""

import json
import shutil

import numpy as np
import pytest
from protocol_policies import CHUNK

from occbench import catalog, init_states
from occbench.env import OccEnv
from occbench.eval.runner import read_records
from occbench.eval.score import score
from occbench.policies.base import Needs

TASK = "scene2_bowl"
SEED = 11
EPISODES = 7
N_INIT = 3
MAX_STEPS = 7
NOOP = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])  # written here, not read from protocol
DOCUMENTED = {  # README, "Outputs": the keys of a line of episodes.jsonl
    "task", "episode", "init_index", "seed", "success", "steps", "wall_s", "subgoals",
    "error", "clipped_actions",
}  # fmt: skip
EXTRA = {"ctx_seed", "ctx_init_index", "ctx_task", "acts", "view_given"}


@pytest.fixture(scope="module")
def three_state_task(tmp_path_factory):
    """scene2_bowl's file beside an init-state file of its first 3 states."""
    folder = tmp_path_factory.mktemp("three")
    (folder / "init_states").mkdir()
    shutil.copy(catalog.resolve(TASK), folder / f"{TASK}.bddl")
    stored = init_states.load(catalog.init_state_file(TASK))
    few = init_states.InitStates(TASK, stored.states[:N_INIT], stored.seeds[:N_INIT],
                                 stored.model_hash)  # fmt: skip
    init_states.save(few, folder / "init_states" / f"{TASK}.npz")
    with np.load(folder / "init_states" / f"{TASK}.npz") as z:  # read back independently
        states = z["states"].copy()
    return str(folder / f"{TASK}.bddl"), states


@pytest.fixture(scope="module")
def run(three_state_task, tmp_path_factory):
    """One scored run; returns (records by episode, dump folder, task path, states)."""
    task, states = three_state_task
    out = tmp_path_factory.mktemp("run")
    dump = out / "dump"
    dump.mkdir()
    score("protocol_policies:Recorder", policy_args={"dump": str(dump)}, tasks=[task],
          episodes=EPISODES, seed=SEED, max_steps=MAX_STEPS, out=out / "score",
          progress=False)  # fmt: skip
    lines = [json.loads(x) for x in (out / "score/episodes.jsonl").read_text().splitlines()]
    records = {r.episode: r for r in read_records(out / "score")}
    return records, lines, dump, task, states


def by_hand(task, state, actions=()):
    """An env restored to ``state``, then 10 no-ops (the warm-up) and ``actions``, by hand."""
    env = OccEnv(task, cameras=("agentview",), image_size=48, sim_state=True)
    try:
        obs, _ = env.reset(seed=0, options={"init_state": state})
        trail = [obs]
        for a in [NOOP] * 10 + list(actions):
            obs, *_ = env.step(a)
            trail.append(obs)
        return trail
    finally:
        env.close()


def test_every_episode_has_its_init_state_and_seed(run):
    records, _, _, _, _ = run
    assert sorted(records) == list(range(EPISODES))
    for i, r in records.items():
        assert r.error is None, r.error
        assert r.init_index == i % N_INIT, (i, r.init_index)
        assert r.seed == SEED + i, (i, r.seed)
        # what the policy was told is what the record says
        assert r.extra["ctx_init_index"] == i % N_INIT and r.extra["ctx_seed"] == SEED + i
        assert r.extra["view_given"] is False  # a vision policy gets no simulator access


def test_the_first_observation_comes_after_exactly_the_warm_up(run):
    records, _, dump, task, states = run
    for k in range(N_INIT):
        trail = by_hand(task, states[k], [NOOP])
        with np.load(dump / f"{k}_{SEED + k}.npz") as z:
            first = {"sim_state": z["sim_state_0"], "agentview": z["agentview_0"]}
        np.testing.assert_array_equal(first["sim_state"], trail[10]["sim_state"])
        np.testing.assert_array_equal(first["agentview"], trail[10]["agentview"])
        # the check has teeth: one warm-up step more or less is another state
        assert not np.array_equal(first["sim_state"], trail[9]["sim_state"])
        assert not np.array_equal(first["sim_state"], trail[11]["sim_state"])
        # and another init state would not do either
        other = by_hand(task, states[(k + 1) % N_INIT])[10]["sim_state"]
        assert not np.array_equal(first["sim_state"], other)
    # episode 3 starts from init state 0 again, seeded differently, and sees the same
    with np.load(dump / f"0_{SEED + 3}.npz") as a, np.load(dump / f"0_{SEED}.npz") as b:
        np.testing.assert_array_equal(a["sim_state_0"], b["sim_state_0"])


def test_chunks_run_open_loop_in_order(run):
    records, _, dump, task, states = run
    r = records[1]
    assert r.steps == MAX_STEPS
    assert r.extra["acts"] == 3  # ceil(7 / 3): one call per chunk, never per step
    trail = by_hand(task, states[1], [*CHUNK, *CHUNK])
    with np.load(dump / f"1_{SEED + 1}.npz") as z:
        # the second and third calls see the state after 3 and 6 chunk actions, in order
        np.testing.assert_array_equal(z["sim_state_1"], trail[10 + 3]["sim_state"])
        np.testing.assert_array_equal(z["sim_state_2"], trail[10 + 6]["sim_state"])
    swapped = by_hand(task, states[1], [CHUNK[1], CHUNK[0], CHUNK[2]])
    assert not np.array_equal(swapped[13]["sim_state"], trail[13]["sim_state"])


def test_in_process_one_action_per_call_and_the_warm_up(three_state_task, tmp_path):
    """The same checks on the worker that every pool runs, in this process."""
    from occbench.eval.runner import EpisodeWorker, RunSettings, episode_specs

    task, states = three_state_task
    settings = RunSettings(policy="protocol_policies:Recorder",
                           policy_args={"dump": str(tmp_path), "chunk": "0"}, tasks=(task,),
                           episodes=5, seed=3, max_steps={task: 4})  # fmt: skip
    specs = episode_specs(settings)
    assert [(s.episode, s.init_index, s.seed) for s in specs] == [
        (0, 0, 3), (1, 1, 4), (2, 2, 5), (3, 0, 6), (4, 1, 7)
    ]  # fmt: skip
    worker = EpisodeWorker(settings)
    try:
        r = worker.run(specs[4])
    finally:
        worker.close()
    assert (r.episode, r.init_index, r.seed, r.steps, r.error) == (4, 1, 7, 4, None)
    assert r.extra["acts"] == 4  # one action per call: one call per step
    trail = by_hand(task, states[1], [CHUNK[0]] * 3)
    with np.load(tmp_path / "1_7.npz") as z:
        for k in range(4):  # call k sees the state after the warm-up and k actions
            np.testing.assert_array_equal(z[f"sim_state_{k}"], trail[10 + k]["sim_state"])
        np.testing.assert_array_equal(z["agentview_0"], trail[10]["agentview"])


def test_the_record_has_exactly_the_documented_keys(run):
    _, lines, _, task, _ = run
    assert len(lines) == EPISODES
    for line in lines:
        assert set(line) == DOCUMENTED | EXTRA, set(line) ^ (DOCUMENTED | EXTRA)
        assert line["task"] == task
        assert isinstance(line["success"], bool) and isinstance(line["steps"], int)
        assert isinstance(line["subgoals"], dict) and line["clipped_actions"] == 0
        assert line["subgoals"] == {"(On akita_black_bowl_1 plate_1)": False}


def test_a_policy_that_reads_the_sim_state_is_marked_privileged(run):
    """Recorder needs ``sim_state`` (not ``privileged``): its run's manifest still says
    privileged, so its row can only go to the privileged table."""
    _, _, dump, _, _ = run
    policy = json.loads((dump.parent / "score" / "run.json").read_text())["manifest"]["policy"]
    assert policy["inputs"]["sim_state"] is True and policy["inputs"]["privileged"] is False
    assert policy["privileged"] is True


def test_the_episode_seed_reaches_the_envs_reset():
    """Restoring an init state overwrites the sampled layout, but the env is still seeded.

    The env's random generator after ``start_episode(seed=s, init_index=k)`` is the one
    of a plain ``reset(seed=s)``: anything random after the reset (a noisy sensor, a
    sampled distractor) is the episode's, not the previous episode's.
    """
    from occbench.protocol import start_episode

    a = OccEnv(TASK, cameras=())
    b = OccEnv(TASK, cameras=())
    try:
        start_episode(a, seed=5, init_index=1)
        b.reset(seed=5)
        draws = a.np_random.random(4)
        np.testing.assert_array_equal(draws, b.np_random.random(4))
        start_episode(a, seed=6, init_index=1)
        assert not np.array_equal(a.np_random.random(4), b.np_random.random(4))
    finally:
        a.close()
        b.close()


def test_start_episode_shows_the_reset_and_each_warm_up_step_to_on_frame():
    """What the certificate measures the warm-up with: frame k after k of the 10 no-ops."""
    from occbench.protocol import start_episode

    env, seen = GoalAt(set()), []
    obs, _ = start_episode(
        env, seed=0, init_index=0, on_frame=lambda k: seen.append((k, env.steps))
    )
    assert seen == [(k, k) for k in range(11)]
    np.testing.assert_array_equal(obs["state"], np.full(8, 10))


def test_subgoals_are_the_goal_atoms_of_info_as_booleans():
    from occbench.protocol import subgoals

    info = {"success": True, "model_hash": "ab" * 32, "(On bowl plate)": np.True_,
            "(Open drawer)": 0}  # fmt: skip
    got = subgoals(info)
    assert got == {"(On bowl plate)": True, "(Open drawer)": False}
    assert all(type(v) is bool for v in got.values())  # JSON-ready, not numpy booleans


def test_init_index_and_seed_rules_at_their_edges():
    from occbench.protocol import episode_seed, init_index

    assert [init_index(i, 3) for i in range(7)] == [0, 1, 2, 0, 1, 2, 0]
    assert [init_index(i, 1) for i in range(3)] == [0, 0, 0]  # one state: every episode's
    assert [init_index(i, 0) for i in range(3)] == [0, 0, 0]  # none stored: no division by 0
    assert [episode_seed(11, i) for i in range(3)] == [11, 12, 13]


class GoalAt:
    """A stand-in env whose goal holds at the policy steps ``at`` (counted after the warm-up).

    Only what an episode touches: reset, step (5-tuple, ``terminated`` when the goal
    holds), the problem, the physics data (checked for instability).
    """

    def __init__(self, at):
        import mujoco

        self.at = set(at)
        self.problem = None
        self.data = mujoco.MjData(mujoco.MjModel.from_xml_string("<mujoco/>"))
        self.steps = 0

    def _info(self):
        won = self.steps - 10 in self.at  # 10: the warm-up, counted here by hand
        return {"success": won, "model_hash": "0" * 64, "(On bowl plate)": won}

    def reset(self, *, seed=None, options=None):
        self.steps = 0
        return {"state": np.zeros(8)}, self._info()

    def step(self, action):
        self.steps += 1
        info = self._info()
        obs = {"state": np.full(8, self.steps)}
        return obs, float(info["success"]), info["success"], False, info


class Counting:
    """A vision policy that counts its calls."""

    needs = Needs()

    def reset(self, ctx):
        self.acts = 0

    def act(self, obs):
        self.acts += 1
        return NOOP


@pytest.mark.parametrize(
    ("at", "steps", "success"),
    [
        ({3}, 3, True),  # the goal holds at step 3 only: the episode ends there, won
        ({3, 4, 5, 6}, 3, True),  # and holding on does not lengthen it
        ({0}, 0, True),  # holding after the warm-up: won before any action
        ({8}, 6, False),  # after max steps: lost, at max steps
        (set(), 6, False),
    ],
)
def test_an_episode_ends_at_the_first_step_the_goal_holds(at, steps, success):
    """Success is read on the step it happens: not one step late, and the episode stops there
    (an episode that ran on past a success held for one step would lose it)."""
    from occbench.eval.episode import EpisodeSpec, run_episode

    policy = Counting()
    r = run_episode(GoalAt(at), policy, EpisodeSpec(TASK, 0, 0, 0, 6), step_timeout=0)
    assert r.error is None, r.error
    assert (r.steps, r.success, policy.acts) == (steps, success, steps)
    assert r.subgoals == {"(On bowl plate)": success}
