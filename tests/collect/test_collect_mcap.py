"""The raw MCAP log: channels, Foxglove schemas, one message per step, readable back."""

import base64
import json
from collections import Counter

import cv2
import numpy as np
from mcap.reader import make_reader

from occbench.collect import CollectConfig, collect
from occbench.dataset import sidecar
from occbench.env import OccEnv

TASK = "scene2_bowl"
STEPS = 7


def test_session_log_has_every_channel(tmp_path):
    root = tmp_path / "ds"
    env = OccEnv(TASK, cameras=(), sim_state=True)
    try:
        summary = collect(
            CollectConfig(
                task=TASK,
                out=root,
                device="scripted",
                episodes=2,
                view="none",
                max_steps=STEPS,
                keep_timeouts=True,
                mcap=root / "raw",
            ),
            env=env,
        )
    finally:
        env.close()
    assert summary.mcap is not None and summary.mcap.parent == root / "raw"
    with open(summary.mcap, "rb") as f:
        reader = make_reader(f)
        summary_record = reader.get_summary()
        messages = list(reader.iter_messages())
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    topics = Counter(channel.topic for _, channel, _ in messages)
    steps = 2 * STEPS
    assert topics == {
        "/device/input": steps,
        "/action": steps,
        "/sim_state": steps,
        "/subgoals": steps,
        "/camera/agentview": steps,
        "/camera/wrist": steps,
        "/events": 4,
    }
    schemas = {
        summary_record.channels[cid].topic: s.name
        for cid in summary_record.channels
        for s in [summary_record.schemas[summary_record.channels[cid].schema_id]]
    }
    assert schemas["/camera/wrist"] == "foxglove.CompressedImage"
    assert schemas["/events"] == "foxglove.Log"
    assert all(ch.message_encoding == "json" for ch in summary_record.channels.values())
    assert metadata["occbench"]["task_id"] == TASK
    by_topic = {}
    for _, channel, message in messages:
        by_topic.setdefault(channel.topic, []).append(json.loads(message.data))
    image = by_topic["/camera/agentview"][0]
    assert image["format"] == "jpeg" and set(image["timestamp"]) == {"sec", "nsec"}
    pixels = cv2.imdecode(np.frombuffer(base64.b64decode(image["data"]), np.uint8), 1)
    assert pixels.shape == (128, 128, 3)
    state = by_topic["/sim_state"][-1]
    assert (state["episode"], state["step"]) == (2, STEPS)
    # the last logged state of an episode is the one its record keeps as final
    records = sidecar.read_episodes(root)
    assert state["state"] == records[1]["final_state"]
    executed, asked = by_topic["/action"][0]["action"], by_topic["/device/input"][0]["action"]
    assert np.allclose(executed, asked, atol=1e-6)  # float32 of what the device asked
    assert "kept (episode 1, " in by_topic["/events"][-1]["message"]
