"""occbench score: plug-in discovery, every failure mode survived, resume, intervals, workers."""

import json

import pytest

from occbench.cli import main
from occbench.eval.runner import RunError, read_records
from occbench.eval.score import score
from occbench.eval.summary import summarize, table_rows, wilson
from occbench.policies import registry

TASK = "scene2_bowl"
FAST = dict(tasks=[TASK], max_steps=6, progress=False)


def test_entry_points_list_the_shipped_policies(capsys):
    assert {"scripted", "noop", "random", "replay"} <= set(registry.entry_points())
    assert main(["policies", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["scripted"]["needs"]["privileged"] is True
    assert rows["noop"]["needs"]["cameras"] == []
    assert rows["random"]["options"] == {"scale": 1.0}


def test_import_path_and_typed_options():
    policy, config = registry.build("fake_policies:Raising", {"at_step": "4"})
    assert config.at_step == 4 and type(policy).__name__ == "Raising"
    with pytest.raises(registry.PolicyError, match="unknown policy option 'nope'.*at_step"):
        registry.build("fake_policies:Raising", {"nope": "1"})
    with pytest.raises(registry.PolicyError, match="'at_step' of .* must be int, got 'x'"):
        registry.build("fake_policies:Raising", {"at_step": "x"})
    with pytest.raises(registry.PolicyError, match="unknown policy 'nosuch'"):
        registry.find("nosuch")


def test_bad_policy_arg_on_the_command_line_exits_2(capsys, tmp_path):
    code = main(
        [
            "score",
            "--policy",
            "random",
            "--policy-arg",
            "scale",
            "--tasks",
            TASK,
            "--out",
            str(tmp_path / "r"),
        ]
    )
    assert code == 2 and "KEY=VALUE" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("policy", "reason"),
    [
        ("fake_policies:Raising", "RuntimeError: boom"),
        ("fake_policies:ReturnsNaN", "NaN"),
        ("fake_policies:WrongShape", "shape (6,)"),
        ("fake_policies:Explodes", "simulation unstable"),
    ],
)
def test_a_failing_episode_is_recorded_and_the_run_goes_on(tmp_path, policy, reason):
    out = tmp_path / "run"
    summary = score(policy, policy_args={"only_episode": "1"}, episodes=3, out=out, **FAST)
    records = sorted(read_records(out), key=lambda r: r.episode)
    assert [r.episode for r in records] == [0, 1, 2]
    assert records[0].error is None and records[2].error is None
    assert reason in records[1].error and records[1].success is False
    assert summary["tasks"][TASK]["errors"] == 1 and summary["tasks"][TASK]["episodes"] == 3


def test_a_hanging_policy_costs_its_episode(tmp_path):
    out = tmp_path / "run"
    score(
        "fake_policies:Sleeps",
        policy_args={"only_episode": "0"},
        episodes=2,
        out=out,
        step_timeout=1.0,
        **FAST,
    )
    records = sorted(read_records(out), key=lambda r: r.episode)
    assert "step timeout (1 s)" in records[0].error
    assert records[1].error is None and records[1].steps == 6


def test_a_dying_worker_costs_its_episode(tmp_path):
    out = tmp_path / "run"
    score("fake_policies:Dies", policy_args={"only_episode": "0"}, episodes=2, out=out, **FAST)
    records = sorted(read_records(out), key=lambda r: r.episode)
    assert records[0].error == "worker died (exit code 3)"
    assert records[1].error is None


def test_out_of_range_actions_are_clipped_and_counted(tmp_path):
    out = tmp_path / "run"
    summary = score("fake_policies:TooBig", episodes=1, out=out, **FAST)
    (record,) = read_records(out)
    assert record.clipped_actions == 6 and record.error is None
    assert summary["tasks"][TASK]["clipped_actions"] == 6


def test_action_chunks_are_executed_open_loop(tmp_path):
    out = tmp_path / "run"
    score("fake_policies:Chunks", episodes=1, out=out, **FAST)
    (record,) = read_records(out)
    assert record.steps == 6 and record.error is None


def test_resume_runs_only_the_missing_episodes(tmp_path):
    out = tmp_path / "run"
    score("random", episodes=3, out=out, **FAST)
    lines = (out / "episodes.jsonl").read_text().splitlines()
    first = {json.loads(line)["episode"]: json.loads(line) for line in lines}
    # a run killed after two episodes, mid-way through writing the third line
    (out / "episodes.jsonl").write_text("\n".join(lines[:2]) + "\n" + lines[2][:17])
    with pytest.raises(RunError, match="--resume"):
        score("random", episodes=3, out=out, **FAST)
    with pytest.raises(RunError, match="other settings"):
        score("random", episodes=3, out=out, resume=True, seed=5, **FAST)
    score("random", episodes=3, out=out, resume=True, **FAST)
    records = read_records(out)
    assert sorted(r.episode for r in records) == [0, 1, 2]
    missing = next(
        r for r in records if r.episode not in {json.loads(x)["episode"] for x in lines[:2]}
    )
    assert missing.steps == first[missing.episode]["steps"]
    assert missing.subgoals == first[missing.episode]["subgoals"]


def test_same_outcomes_with_one_and_two_workers(tmp_path):
    outcomes = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        score("scripted", episodes=4, workers=workers, out=out, tasks=[TASK], progress=False)
        outcomes.append(
            sorted((r.episode, r.init_index, r.seed, r.success, r.steps) for r in read_records(out))
        )
    assert outcomes[0] == outcomes[1]
    assert all(o[3] for o in outcomes[0])  # the expert solves them


def test_outputs_have_the_documented_layout(tmp_path):
    out = tmp_path / "run"
    score("noop", episodes=2, out=out, **FAST)
    summary = json.loads((out / "summary.json").read_text())
    task = summary["tasks"][TASK]
    assert set(task) >= {"episodes", "successes", "success_rate", "ci95", "errors"}
    assert task["episodes"] == 2 and task["successes"] == 0 and task["ci95"][0] == 0.0
    manifest = summary["manifest"]
    assert manifest["versions"]["mujoco"] == "3.9.0" and manifest["gl_backend"] == "egl"
    assert manifest["task_sha256"][TASK] and manifest["policy"]["name"] == "noop"
    assert manifest["protocol"]["warmup_steps"] == 10
    assert (out / "table.md").read_text().splitlines()[2].startswith("| noop | 0.0 |")
    assert (out / "success.png").stat().st_size > 1000
    record = json.loads((out / "episodes.jsonl").read_text().splitlines()[0])
    assert set(record) >= {
        "task",
        "init_index",
        "seed",
        "success",
        "steps",
        "wall_s",
        "subgoals",
        "error",
    }


def test_wilson_interval_known_values():
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson(37, 50) == pytest.approx((0.6045, 0.8413), abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)


def test_table_layout_is_the_papers():
    from occbench.eval.episode import EpisodeRecord

    recs = [EpisodeRecord("a", i, i, i, i < 2, 5, 0.1, {}) for i in range(4)]
    recs += [EpisodeRecord("b", i, i, i, True, 5, 0.1, {}) for i in range(4)]
    s = summarize(recs, "p", ["a", "b"], {})
    assert s["average"] == pytest.approx(0.75)
    assert table_rows([s], ["a", "b"]).splitlines() == [
        "| Policy | a | b | Avg. |",
        "|---|---:|---:|---:|",
        "| p | 50.0 | 100.0 | 75.0 |",
    ]


@pytest.mark.slow
def test_ray_backend_gives_the_local_backends_outcomes(tmp_path):
    pytest.importorskip("ray")
    outcomes = []
    for backend in ("local", "ray"):
        out = tmp_path / backend
        score(
            "scripted",
            episodes=3,
            workers=2,
            backend=backend,
            out=out,
            tasks=[TASK],
            progress=False,
        )
        outcomes.append(
            sorted(
                (r.episode, r.success, r.steps, tuple(r.subgoals.items()))
                for r in read_records(out)
            )
        )
    assert outcomes[0] == outcomes[1]
