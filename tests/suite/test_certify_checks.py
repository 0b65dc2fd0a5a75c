"""The certificate's three checks, value for value, with and without expert episodes.

Written against mutants that tests/suite/test_certify.py let live (make mutate, issue 18.7):
the checks' JSON keys, the statistics' keys, and which mean each check reads (the episode's
mean, the approach's, the start's) when the certificate has episodes and when it has none.
"""

import pytest

from occbench.suite.certify import EpisodeTrace, TaskCertificate


def traced():
    """Frames 0, 4, 8, 12; the approach ends at frame 8: every mean differs from the others."""
    trace = EpisodeTrace(0, True, [0, 4, 8, 12], 8)
    trace.fractions = {
        "agentview": [0.1, 0.2, 0.3, 0.6],  # episode mean 0.3, start 0.1
        "wrist": [0.0, 0.2, 0.9, 0.9],  # approach mean 0.1, episode mean 0.5, start 0.0
        "ring_060": [0.8, 0.2, 0.2, 0.2],  # start 0.8, episode mean 0.35
        "ring_120": [0.75, 0.9, 0.9, 0.9],  # start 0.75, episode mean 0.8625
    }
    cert = TaskCertificate("t", "cue", episodes=[trace])
    cert.fractions = {c: {"cue": [v[0]], "other": [0.5]} for c, v in trace.fractions.items()}
    return cert


def test_checks_with_episodes_read_episode_approach_and_start():
    checks = traced().checks()
    assert checks == {
        "agent_view_episode_mean": {"value": pytest.approx(0.3), "max": 0.35, "ok": True},
        "wrist_approach_mean": {"value": pytest.approx(0.1), "max": 0.35, "ok": True},
        "best_ring_at_start": {
            "camera": "ring_060",
            "value": pytest.approx(0.8),
            "min": 0.70,
            "ok": True,
        },  # fmt: skip
    }
    assert traced().best_view == ("ring_120", pytest.approx(0.8625))


def test_checks_without_episodes_read_the_init_states():
    cert = traced()
    cert.episodes = []
    checks = cert.checks()
    assert checks["agent_view_episode_mean"] == {"value": pytest.approx(0.1), "max": 0.35,
                                                 "ok": True}  # fmt: skip
    assert checks["wrist_approach_mean"] == {"value": 0.0, "max": 0.35, "ok": True}
    assert checks["best_ring_at_start"]["camera"] == "ring_060"
    assert cert.best_view == cert.best_ring == ("ring_060", pytest.approx(0.8))


def test_stat_is_mean_and_min_over_the_init_states():
    cert = traced()
    cert.fractions["agentview"]["cue"] = [0.2, 0.6, 0.1]
    assert cert.stat("agentview", "cue") == {"mean": pytest.approx(0.3), "min": 0.1}
    layout = cert.as_json()
    assert layout["cameras"]["agentview"] == {
        "cue": {"mean": pytest.approx(0.3), "min": 0.1},
        "other": {"mean": 0.5, "min": 0.5},
    }
    assert layout["critical_object"] == "cue" and layout["passed"] is True
