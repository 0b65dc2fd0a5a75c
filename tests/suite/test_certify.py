"""The occlusion certificate along expert episodes: thresholds, the approach, whole projections."""

import dataclasses
import re

import mujoco
import numpy as np
import pytest
from board_records import first_solved

from occbench import catalog, init_states
from occbench.cli import main
from occbench.env import OccEnv
from occbench.objects.builtin.containers import PLATE_RADIUS
from occbench.scene.ring import ring
from occbench.scene.visibility import resolve_target, visible_fraction
from occbench.suite import calibrate, section2
from occbench.suite.certify import (
    AGENT_MAX,
    RING_MIN,
    WRIST_MAX,
    CertifyError,
    EpisodeTrace,
    TaskCertificate,
    _box_distance,
    certify_task,
)

CAMS = ("agentview", "wrist", "ring_060", "ring_120")


def _cert(agent: float, wrist_approach: float, ring_start: float, wrist_late: float = 1.0):
    """One episode of frames 0, 4, 8, 12; the approach ends at frame 8."""
    trace = EpisodeTrace(0, True, [0, 4, 8, 12], 8)
    trace.fractions = {
        "agentview": [agent] * 4,
        "wrist": [wrist_approach, wrist_approach, wrist_late, wrist_late],
        "ring_060": [ring_start, 0.0, 0.0, 0.0],
        "ring_120": [0.0, 0.4, 0.4, 0.4],
    }
    cert = TaskCertificate("t", "cue", episodes=[trace])
    cert.fractions = {c: {"cue": [trace.fractions[c][0]]} for c in CAMS}
    return cert


def test_thresholds_hold_exactly_at_their_values():
    assert (AGENT_MAX, WRIST_MAX, RING_MIN) == (0.35, 0.35, 0.70)
    assert _cert(0.35, 0.35, 0.70).passed
    checks = _cert(0.36, 0.35, 0.70).checks()
    assert not checks["agent_view_episode_mean"]["ok"] and checks["wrist_approach_mean"]["ok"]
    assert not _cert(0.35, 0.36, 0.70).passed
    checks = _cert(0.35, 0.35, 0.69).checks()
    assert not checks["best_ring_at_start"]["ok"] and checks["best_ring_at_start"]["camera"] == (
        "ring_060"
    )


def test_wrist_counts_only_the_warm_up_and_approach_and_best_view_the_whole_episode():
    cert = _cert(0.0, 0.30, 0.9, wrist_late=1.0)  # the wrist sees the cue only after the approach
    assert cert.approach_mean("wrist") == pytest.approx(0.30)
    assert cert.episode_mean("wrist") == pytest.approx(0.65)
    assert cert.passed
    # ring_060 sees it best at the start, ring_120 over the episode
    assert cert.best_ring == ("ring_060", pytest.approx(0.9))
    assert cert.best_view == ("ring_120", pytest.approx(0.30))


def test_box_distance_is_zero_inside_and_the_gap_outside():
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body pos="1 0 0" euler="0 0 90">'
        '<geom type="box" size="0.1 0.2 0.05"/></body></worldbody></mujoco>'
    )
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geoms = np.array([0])
    assert _box_distance(data, model, geoms, np.array([1.0, 0.0, 0.0])) == 0.0
    # rotated 90 degrees: the 0.2 half-size lies along world x
    assert _box_distance(data, model, geoms, np.array([1.25, 0.0, 0.0])) == pytest.approx(0.05)
    assert _box_distance(data, model, geoms, np.array([1.0, 0.15, 0.0])) == pytest.approx(0.05)


NOOP = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])  # the warm-up no-op, written here
EXPERT_STEPS = 36  # scene2_bowl's expert comes within 5 cm of the bowl at policy step 32


@pytest.fixture(scope="module")
def traced():
    """The certificate's expert episode on scene2_bowl from init state 0 (agent view only,
    every frame at 32 px, 36 policy steps), then the same episode by hand on the same env:
    the state after every frame and the grip site's distance to the plate and the bowl."""
    from occbench.policies.scripted import ScriptedPolicy
    from occbench.protocol import EpisodeContext
    from occbench.scene.render import CameraRenderer
    from occbench.scene.visibility import targets_of
    from occbench.suite.certify import expert_trace

    env = OccEnv("scene2_bowl", cameras=(), extra_cameras=ring("libero"))
    renderer = CameraRenderer(env.model)
    try:
        critical, _ = targets_of(env)
        trace = expert_trace(env, renderer, "scene2_bowl", 0, ["agentview"], critical,
                             size=32, every=1, max_steps=EXPERT_STEPS)  # fmt: skip
        after = env.get_state()
        near = [resolve_target(env.model, env.scene.index, n)
                for n in ("plate_1", "akita_black_bowl_1")]  # fmt: skip
        view = env.scene_view()
        states, distances = [], []

        def frame():
            states.append(env.get_state())
            distances.append(min(_box_distance(env.data, env.model, t.geoms, view.eef_pos)
                                 for t in near))  # fmt: skip

        obs, _ = env.reset(seed=0, options={"init_state": 0})
        frame()
        for _ in range(10):
            obs, *_ = env.step(NOOP)
            frame()
        expert = ScriptedPolicy()
        expert.reset(EpisodeContext("scene2_bowl", env.problem, view, seed=0, init_index=0))
        pending = []
        for _ in range(EXPERT_STEPS):
            pending = pending or list(np.atleast_2d(expert.act(obs)))
            obs, *_ = env.step(np.clip(pending.pop(0), -1.0, 1.0))
            frame()
        return trace, after, states, distances
    finally:
        renderer.close()
        env.close()


def test_the_certificates_episode_starts_after_exactly_the_warm_up(traced):
    """Frame 0 is the init state, frames 1-10 the warm-up, 10 + k policy step k: the episode
    the certificate measures is the protocol's (10 no-ops), step for step."""
    trace, after, states, _ = traced
    assert trace.frames == list(range(11 + EXPERT_STEPS))
    assert len(trace.fractions["agentview"]) == 11 + EXPERT_STEPS
    np.testing.assert_array_equal(after, states[-1])
    assert not np.array_equal(after, states[-2])  # one step more or less is another state


def test_the_approach_ends_at_the_first_frame_within_5_cm(traced):
    trace, _, _, distances = traced
    first = next(k for k, d in enumerate(distances) if d <= 0.05)
    assert 10 < first < 10 + EXPERT_STEPS, distances  # after the warm-up, within the trace
    assert trace.approach_end == first, (trace.approach_end, distances[trace.approach_end])
    assert distances[first - 1] > 0.05


def test_a_sliver_at_the_frame_edge_is_a_small_fraction():
    env = OccEnv("tests/data/bddl/predicates_scene.bddl", cameras=(), extra_cameras=ring())
    env.reset(seed=0)
    from occbench.scene.render import CameraRenderer

    r = CameraRenderer(env.model)
    plate = resolve_target(env.model, env.scene.index, "plate_1")
    inst = env.scene.index.instance("plate_1")
    q = env.data.qpos[inst.free_qpos : inst.free_qpos + 3]
    q[:2] = [-0.1, -0.05]  # in the open, under the overhead camera
    mujoco.mj_forward(env.model, env.data)
    full, _ = visible_fraction(r, env.data, "overhead", plate, 128)
    assert full == pytest.approx(1.0, abs=0.02)
    cam = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_CAMERA, "overhead")
    half_width = (env.data.cam_xpos[cam][2] - q[2]) * np.tan(np.radians(31.0))
    # the plate's centre beyond the frame's edge by 0.7 of its radius: a sliver shows
    q[:2] = [-0.1, -(half_width + 0.7 * PLATE_RADIUS)]
    mujoco.mj_forward(env.model, env.data)
    frac, mask = visible_fraction(r, env.data, "overhead", plate, 128)
    assert mask.sum() > 0 and mask[:, 0].any() | mask[:, -1].any() | mask[0].any() | mask[-1].any()
    assert 0.0 < frac < 0.4, frac
    r.close()
    env.close()


def test_bad_counts_are_one_line(capsys):
    assert main(["certify", "scene2_bowl", "--every", "0"]) == 2
    assert "--every must be at least 1" in capsys.readouterr().err
    with pytest.raises(CertifyError, match="--states must be at least 1"):
        certify_task("scene2_bowl", states=0)


@pytest.mark.parametrize("where", ["FILE/png", "/proc/occbench_png"])
def test_a_png_folder_that_cannot_be_written_is_refused_before_any_render(
    tmp_path, capsys, monkeypatch, where
):
    from occbench.suite import certify as cf

    afile = tmp_path / "file"
    afile.write_text("x")
    png = where.replace("FILE", str(afile))
    monkeypatch.setattr(cf, "certify", lambda *a, **k: pytest.fail("rendered before refusing"))
    monkeypatch.setattr(cf, "has_cue", lambda *a, **k: pytest.fail("read a task before refusing"))
    assert main(["certify", "scene2_bowl", "--png", png]) == 2
    err = capsys.readouterr().err
    assert f"--png {png}:" in err or f"--png {png} is under /proc" in err
    assert "Traceback" not in err and afile.read_text() == "x"


def test_a_scene_whose_cue_is_in_plain_view_fails(tmp_path):
    """scene2_bowl without the cabinet (and the box on it): the agent view sees the plate."""
    text = catalog.resolve("scene2_bowl").read_text()
    drop = ("cabinet_region", "wooden_cabinet_1 - wooden_cabinet", "(On wooden_cabinet_1",
            "white_storage_box")  # fmt: skip
    text = "\n".join(ln for ln in text.splitlines() if not any(d in ln for d in drop))
    # the plate inside the agent view's frame (its patch reaches past the frame's left edge)
    text = re.sub(r"\(left_plate_region .*", "(left_plate_region (:target kitchen_table) "
                  "(:ranges ((-0.17 -0.30 -0.13 -0.26))))", text)  # fmt: skip
    path = tmp_path / "scene2_bowl.bddl"
    path.write_text(text)
    init_states.save(calibrate.generate(path, 1, progress=False), init_states.path_for(path))
    cert = certify_task(str(path), every=8)
    assert cert.episodes and cert.episodes[0].success
    checks = cert.checks()
    assert checks["agent_view_episode_mean"]["value"] > 0.8
    assert not checks["agent_view_episode_mean"]["ok"] and not cert.passed
    assert checks["best_ring_at_start"]["ok"]


MOVED_STOVE = (
    "the stove is placed anew at each init state (the knob's place is critical), so the "
    "arm lifting the pot at step 80 no longer stands on ring_300's line to the knob in the "
    "lite look: on init state 0 ring_300 sees it as well as ring_120 (0.93 vs 0.88; in "
    "LIBERO's world, on init state 1, 120 still beats 300); see leaderboard/certificate.md"
)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["scene8_moka", "occlusion/scene8_moka"])
def test_the_papers_section_2_ring_240_is_informative_early_then_self_occluded(task):
    """240 sees the knob early and less at the end (the pot on the cabinet in its way), on
    the first init state the board's expert solves.

    In both looks (tools/section2.py over the expert episodes: leaderboard/certificate.md).
    """
    first = first_solved(task)
    cert = certify_task(task, states=first + 1, every=2)
    assert cert.episodes[first].success
    s = section2.statements(cert.episodes[first])
    assert s.self_occluded_later, s
    assert cert.passed, cert.checks()


@pytest.mark.slow
@pytest.mark.parametrize(
    "task",
    [pytest.param("scene8_moka", marks=pytest.mark.xfail(strict=True, reason=MOVED_STOVE)),
     "occlusion/scene8_moka"],
)  # fmt: skip
def test_the_papers_section_2_ring_120_beats_300_at_step_80(task):
    """Section 2: the 120 degree view sees the knob better than the 300 degree one at step 80."""
    first = first_solved(task)
    cert = certify_task(task, states=first + 1, every=2)
    assert section2.statements(cert.episodes[first]).sees_better_at_80


def test_section_2_reads_step_80_the_early_and_late_frames_and_the_dip():
    """On a made-up trace: which frame is step 80, which frames are early, late and the dip."""
    frames = list(range(0, 2 * 150, 2))  # frames 0..298: policy steps up to 288
    t = np.asarray(frames, dtype=float)
    r240 = np.where(t < 40, 1.0, 0.9)  # early: 1.0 up to frame 38
    r240[(t >= 100) & (t < 140)] = 0.1  # the dip: frames 100-138, policy steps 90-128
    r240[-10:] = 0.4
    trace = EpisodeTrace(3, True, frames, 20, {
        "ring_120": list(np.where(t == 90, 0.95, 0.0)),
        "ring_300": list(np.where(t == 90, 0.30, 1.0)),
        "ring_240": list(r240),
    })  # fmt: skip
    s = section2.statements(trace)
    assert (s.init_index, s.ring_120_at_80, s.ring_300_at_80) == (3, 0.95, 0.30)
    assert s.ring_240_early == 1.0 and s.ring_240_late == pytest.approx(0.4)
    assert s.ring_240_dip == pytest.approx(0.1) and s.ring_240_dip_step == 90
    assert s.sees_better_at_80 and s.self_occluded_later
    # informative early: the certificate's bar for a ring camera that sees the cue (0.70)
    assert dataclasses.replace(s, ring_240_early=0.70, ring_240_late=0.39).self_occluded_later
    assert not dataclasses.replace(s, ring_240_early=0.69, ring_240_late=0.0).self_occluded_later
    assert not dataclasses.replace(s, ring_240_early=0.70, ring_240_late=0.41).self_occluded_later
    summ = section2.summary([s, dataclasses.replace(s, ring_300_at_80=0.6)])
    assert summ["sees_better_at_80"] == 1 and summ["ring_120_above_300_at_80"] == 2
    assert summ["ring_300_at_80"] == pytest.approx({"median": 0.45, "min": 0.3, "max": 0.6})
    with pytest.raises(ValueError, match="every 2nd frame"):
        section2.statements(EpisodeTrace(0, True, frames[::2], 20, trace.fractions))
    with pytest.raises(ValueError, match="ended before policy step 80"):
        short = {c: v[:40] for c, v in trace.fractions.items()}
        section2.statements(EpisodeTrace(0, True, frames[:40], 20, short))


def test_a_file_without_a_cue_reports_its_objects_of_interest(tmp_path, capsys):
    """What ``certify --suite libero_goal`` prints: objects of interest at the init states."""
    import json

    lines = catalog.resolve("scene2_bowl").read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("; Critical cue:"))
    lines = lines[:start] + [ln for ln in lines[start + 1 :] if not ln.startswith(";   ")]
    path = tmp_path / "plain.bddl"
    path.write_text("\n".join(lines))
    assert catalog.load(str(path)).critical_cue is None
    init_states.save(calibrate.generate(path, 2, progress=False), init_states.path_for(path))
    assert main(["certify", str(path), "--states", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)["objects"][str(path)]
    objects = report["cameras"]
    assert set(objects) == {"agentview", "wrist"} and report["unmeasured"] == []
    assert objects["agentview"]["plate_1"]["mean"] < 0.1  # behind the cabinet
    assert objects["agentview"]["akita_black_bowl_1"]["mean"] > 0.5
