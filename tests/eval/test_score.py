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


@pytest.mark.parametrize(
    ("isolation", "reason"),
    [("auto", "the policy's process died (exit code 3)"), ("none", "worker died (exit code 3)")],
)
def test_a_dying_worker_costs_its_episode(tmp_path, isolation, reason):
    out = tmp_path / "run"
    score("fake_policies:Dies", policy_args={"only_episode": "0"}, episodes=2, out=out,
          isolation=isolation, **FAST)  # fmt: skip
    records = sorted(read_records(out), key=lambda r: r.episode)
    assert records[0].error == reason
    assert records[1].error is None and records[1].steps == 6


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


def test_resume_matches_finished_episodes_by_task_and_number(tmp_path):
    """Episode 0 of scene2_bowl done, episode 0 of scene1_bowl not: resume plays the latter."""
    out = tmp_path / "run"
    two = dict(tasks=[TASK, "scene1_bowl"], max_steps=2, progress=False, isolation="none")
    score("noop", episodes=1, out=out, **two)
    lines = (out / "episodes.jsonl").read_text().splitlines()
    kept = [x for x in lines if json.loads(x)["task"] == TASK]
    assert len(kept) == 1 and len(lines) == 2
    (out / "episodes.jsonl").write_text(kept[0] + "\n")
    score("noop", episodes=1, out=out, resume=True, **two)
    records = read_records(out)
    assert sorted((r.task, r.episode) for r in records) == [("scene1_bowl", 0), (TASK, 0)]
    assert all(r.error is None and r.steps == 2 for r in records)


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
    # 0 of 2: Wilson's upper bound z^2/2 / (1 + z^2/2) = 0.658, as the boards show it
    assert (out / "table.md").read_text().splitlines()[2] == "| noop | 0.0 [0-66] | 0.0 |"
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
    # Wilson by hand (z = 1.96, z^2 = 3.8415): 2 of 4 -> 0.5 -+ 0.350 = [15, 85];
    # 4 of 4 -> centre 0.755, half 0.245 -> [51, 100]
    assert table_rows([s], ["a", "b"]).splitlines() == [
        "| Policy | a | b | Avg. |",
        "|---|---:|---:|---:|",
        "| p | 50.0 [15-85] | 100.0 [51-100] | 75.0 |",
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


# -- a run folder belongs to one run, of one version of its inputs (issue 28.4) ----------


def one_line(capsys):
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


RESUME = ["score", "--policy", "noop", "--tasks", TASK, "--episodes", "1", "--max-steps", "6",
          "--resume", "--out"]  # fmt: skip


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("garbage", "is not readable JSON (Expecting value: line 1 column 1 (char 0))"),
        ("[1, 2]", "has no settings"),
        ('{"manifest": {}}', "has no settings"),
        ('{"settings": "x"}', "has no settings"),
    ],
)
def test_resume_of_a_folder_whose_run_json_is_broken_is_one_line(tmp_path, capsys, text, message):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text(text)
    assert main([*RESUME, str(out)]) == 2
    assert one_line(capsys) == f"{out / 'run.json'} {message}: nothing to resume; use another --out"
    assert (out / "run.json").read_text() == text and not (out / "episodes.jsonl").exists()


def copied_task(tmp_path):
    """A task of its own folder (file and init states), so its init states can be edited."""
    import shutil

    from occbench import catalog

    folder = tmp_path / "copy"
    (folder / "init_states").mkdir(parents=True)
    shutil.copy(catalog.resolve(TASK), folder / f"{TASK}.bddl")
    npz = catalog.init_state_file(TASK)
    shutil.copy(npz, folder / "init_states" / npz.name)
    return str(folder / f"{TASK}.bddl"), folder / "init_states" / npz.name


def test_a_run_records_its_init_states_sha256_and_refuses_a_resume_after_they_change(tmp_path):
    import hashlib

    import numpy as np

    from occbench.eval import runner
    from occbench.eval.score import manifest

    task, npz = copied_task(tmp_path)
    out = tmp_path / "run"
    settings = runner.RunSettings("noop", tasks=(task,), episodes=1, max_steps={task: 6},
                                  isolation="process")  # fmt: skip
    runner.prepare_out(out, settings, False, manifest(settings))  # what a run does first
    before = hashlib.sha256(npz.read_bytes()).hexdigest()
    run = json.loads((out / "run.json").read_text())
    assert run["manifest"]["init_state_sha256"] == {task: before}
    with np.load(npz) as z:
        data = dict(z)
    data["states"] = data["states"] + 0.01
    np.savez(npz, **data)
    after = hashlib.sha256(npz.read_bytes()).hexdigest()
    with pytest.raises(
        RunError,
        match=f"--resume: {task}'s init_state_sha256 is {after[:12]} now, {before[:12]} when "
        "the run began; its episodes would mix two versions",
    ):
        score("noop", tasks=[task], episodes=1, max_steps=6, out=out, resume=True,
              progress=False)  # fmt: skip
    assert not (out / "episodes.jsonl").exists()


def test_a_resume_of_a_run_json_without_init_state_hashes_is_refused(tmp_path):
    from occbench.eval import runner
    from occbench.eval.score import manifest

    out = tmp_path / "run"
    settings = runner.RunSettings("noop", tasks=(TASK,), episodes=1, max_steps={TASK: 6},
                                  isolation="process")  # fmt: skip
    info = manifest(settings)
    del info["init_state_sha256"]
    runner.prepare_out(out, settings, False, info)
    with pytest.raises(RunError, match="run.json does not record init_state_sha256"):
        score("noop", episodes=1, out=out, resume=True, **FAST)


def test_a_second_run_into_a_held_folder_is_refused_and_writes_nothing(tmp_path, capsys):
    """The issue's case: a run holds the folder (here another process) while a second starts."""
    import subprocess
    import sys

    out = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from pathlib import Path; "
         "from occbench.eval.runner import locked\n"
         f"with locked(Path({str(out)!r})):\n    print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        argv = ["score", "--policy", "noop", "--tasks", TASK, "--episodes", "1", "--max-steps",
                "6", "--out", str(out)]  # fmt: skip
        assert main(argv) == 2
        assert one_line(capsys) == (
            f"{out}: another run (pid {holder.pid}) is writing into this folder; wait for it to "
            "end, or use another --out"
        )
        assert sorted(p.name for p in out.iterdir()) == [".lock"]  # no run.json, no records
    finally:
        holder.kill()
        holder.wait()
    score("noop", episodes=1, out=out, **FAST)  # the holder gone, the folder is free
    assert len(read_records(out)) == 1


def test_a_run_holds_its_folder_while_it_runs(tmp_path):
    from occbench.eval import runner

    out = tmp_path / "run"
    with runner.locked(out):
        with pytest.raises(RunError, match="another run .* is writing into this folder"):
            score("noop", episodes=1, out=out, **FAST)
        with pytest.raises(RunError, match="another run"):
            with runner.locked(out):
                pass
    with runner.locked(out):  # released when the run ends
        pass
