"""The raw log of a session: one MCAP file, every control step, scrubbable in Foxglove.

Channels (JSON encoding; Foxglove's well-known schemas where one fits):

    /device/input          occbench.DeviceInput: the device's action, events and raw report
    /action                occbench.Action: the action executed
    /sim_state             occbench.SimState: the flattened MuJoCo state after the step
    /subgoals              occbench.Subgoals: success, how long it has held, each sub-goal
    /camera/<name>         foxglove.CompressedImage: JPEG frames after the step
    /events                foxglove.Log: episodes starting, kept, discarded, restarted

Everything about a session is logged, dropped episodes included; the dataset holds
only the kept ones. The file's metadata record names the task, model and device.
"""

from __future__ import annotations

import base64
import json
import time
from pathlib import Path
from typing import IO, Any

import numpy as np

from occbench.collect.recorder import StepInfo

_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
}
# Foxglove's well-known schemas, as JSON schemas (field names and meaning per its docs)
COMPRESSED_IMAGE = {
    "title": "foxglove.CompressedImage",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
}
LOG = {
    "title": "foxglove.Log",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer"},
    },
}


def _schema(title: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "type": "object", "properties": properties}


_ARRAY = {"type": "array", "items": {"type": "number"}}
_STEP = {"timestamp": _TIME, "episode": {"type": "integer"}, "step": {"type": "integer"}}
SCHEMAS: dict[str, dict[str, Any]] = {
    "/device/input": _schema(
        "occbench.DeviceInput",
        {**_STEP, "action": _ARRAY, "events": {"type": "array"}, "raw": {"type": "object"}},
    ),
    "/action": _schema("occbench.Action", {**_STEP, "action": _ARRAY}),
    "/sim_state": _schema("occbench.SimState", {**_STEP, "state": _ARRAY}),
    "/subgoals": _schema(
        "occbench.Subgoals",
        {
            **_STEP,
            "success": {"type": "boolean"},
            "held": {"type": "integer"},
            "goals": {"type": "array"},
        },
    ),
    "/events": LOG,
}
INFO, WARNING = 2, 3


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.generic,)):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [_jsonable(v) for v in value]
    return value


class SessionLog:
    """An MCAP file being written; a recorder step sink."""

    def __init__(
        self,
        path: str | Path,
        cameras: tuple[str, ...],
        metadata: dict[str, str],
        jpeg_quality: int = 90,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "wb")  # closed in close()
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="occbench collect")
        self._writer.add_metadata("occbench", {k: str(v) for k, v in metadata.items()})
        self.jpeg_quality = jpeg_quality
        self._channels: dict[str, int] = {}
        for topic, schema in SCHEMAS.items():
            self._channels[topic] = self._register(topic, schema)
        self.cameras = cameras
        for cam in cameras:
            self._channels[f"/camera/{cam}"] = self._register(f"/camera/{cam}", COMPRESSED_IMAGE)
        self.episode = 0
        self.counts: dict[str, int] = dict.fromkeys(self._channels, 0)

    def _register(self, topic: str, schema: dict[str, Any]) -> int:
        sid = self._writer.register_schema(
            name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode()
        )
        return self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)

    def _write(self, topic: str, t_ns: int, message: dict[str, Any]) -> None:
        data = json.dumps(_jsonable({"timestamp": _stamp(t_ns), **message})).encode()
        self._writer.add_message(
            self._channels[topic],
            log_time=t_ns,
            data=data,
            publish_time=t_ns,
            sequence=self.counts[topic],
        )
        self.counts[topic] += 1

    def event(self, text: str, level: int = INFO) -> None:
        """A line on ``/events``."""
        self._write(
            "/events",
            time.time_ns(),
            {"level": level, "message": text, "name": "occbench.collect", "file": "", "line": 0},
        )

    def begin_episode(self, episode: int, text: str) -> None:
        """Steps from now on belong to episode number ``episode`` of this session."""
        self.episode = episode
        self.event(text)

    def on_step(self, step: StepInfo) -> None:
        """Log one control step on every channel."""
        import cv2

        t = time.time_ns()
        head = {"episode": self.episode, "step": step.step}
        self._write(
            "/device/input",
            t,
            {
                **head,
                "action": step.device.action,
                "events": sorted(step.device.events),
                "raw": dict(step.device.raw),
            },
        )
        self._write("/action", t, {**head, "action": step.action})
        self._write("/sim_state", t, {**head, "state": step.observation["sim_state"]})
        goals = [{"name": n, "ok": ok} for n, ok in step.subgoals.items()]
        self._write(
            "/subgoals",
            t,
            {**head, "success": step.streak > 0, "held": step.streak, "goals": goals},
        )
        quality = [int(cv2.IMWRITE_JPEG_QUALITY), self.jpeg_quality]
        for cam in self.cameras:
            ok, jpeg = cv2.imencode(".jpg", step.observation[cam][:, :, ::-1], quality)
            if ok:
                self._write(
                    f"/camera/{cam}",
                    t,
                    {"frame_id": cam, "format": "jpeg", "data": base64.b64encode(jpeg).decode()},
                )

    def close(self) -> None:
        """Write the summary and close the file; safe to call twice."""
        if self._file.closed:
            return
        try:
            self._writer.finish()
        finally:
            self._file.close()
