"""A policy served by LeRobot's async-inference policy server (gRPC), as its robot client talks.

    python -m lerobot.async_inference.policy_server --host=0.0.0.0 --port=8080   # GPU box
    occbench score --policy lerobot_server --policy-arg host=gpu-box --policy-arg port=8080 \\
        --policy-arg path=/ckpts/act_bowl --policy-arg policy_type=act ...

LeRobot's protocol (``lerobot.async_inference.robot_client``): ``Ready``, then
``SendPolicyInstructions`` with a ``RemotePolicyConfig`` (policy type, checkpoint path on
the server, the observation features, actions per chunk, device), then per call
``SendObservations`` (a ``TimedObservation`` of the robot's raw observation: one float
per state entry, an H x W x 3 image per camera, the task's instruction) and
``GetActions``, whose answer is a list of ``TimedAction``. This client sends every
observation with ``must_go`` (the server never skips it as too similar) and plays the
first ``replan`` actions of each chunk open loop. LeRobot's messages are pickles: the
answer is read by an unpickler that admits only ``TimedAction`` and tensors, loading
tensor storage with ``torch.load(weights_only=True)``.

The server loads the checkpoint when told (``SendPolicyInstructions``); a server that
is not there, cannot load it or answers a probe observation wrongly is refused when
the client is built, before any episode. Latency per call and the lost-connection
behaviour are those of the openpi client (``latency_ms``, ``PolicyUnavailable``).
"""

from __future__ import annotations

import io
import pickle
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.policies.servers.client import ServedPolicy

STATE_NAMES = tuple(f"state_{i}" for i in range(8))
"""The raw observation's names of occbench's 8 state entries (eef pos, axis-angle, fingers)."""


@dataclass(frozen=True)
class LeRobotServerConfig:
    """Where LeRobot's policy server is and what it is told to load; every default is here.

    Attributes:
        host: the server's host name or address.
        port: its port (LeRobot's default 8080).
        path: the checkpoint, as the server's machine sees it (``pretrained_name_or_path``).
        policy_type: the checkpoint's policy type (``act``, ``smolvla``, ``pi0``...).
        device: where the server runs it (``cpu``, ``cuda``, ``mps``).
        actions_per_chunk: actions the server returns per call.
        replan: actions of each chunk executed open loop before the next call.
        cameras: comma-separated occbench cameras sent, each under its own name
            (the policy's ``observation.images.<camera>``; rename on the server with
            ``rename_map`` otherwise).
        image_size: side at which occbench renders them (the server resizes to the
            policy's own).
        instruction: the task text sent (empty: the task's language).
        probe: send one blank observation when connecting and refuse a server whose
            answer is not a chunk of 7-D actions.
        connect_timeout: seconds to wait for ``Ready``.
        load_timeout: seconds the server may take to load the checkpoint.
        call_timeout: seconds one call (observation and actions) may take.
    """

    host: str = "localhost"
    port: int = 8080
    path: str = ""
    policy_type: str = "act"
    device: str = "cpu"
    actions_per_chunk: int = 50
    replan: int = 10
    cameras: str = "agentview,wrist"
    image_size: int = 256
    instruction: str = ""
    probe: bool = True
    connect_timeout: float = 10.0
    load_timeout: float = 300.0
    call_timeout: float = 60.0


class _ActionsUnpickler(pickle.Unpickler):
    """Admits what a list of ``TimedAction`` holds, and nothing else."""

    ALLOWED = {
        ("lerobot.async_inference.helpers", "TimedAction"),
        ("torch._utils", "_rebuild_tensor_v2"),
        ("collections", "OrderedDict"),
    }

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) == ("torch.storage", "_load_from_bytes"):
            return _storage
        if (module, name) in self.ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"the answer names {module}.{name}, not an action chunk")


def _storage(data: bytes) -> Any:
    import torch

    return torch.load(io.BytesIO(data), weights_only=True)


def read_actions(data: bytes) -> np.ndarray:
    """A ``GetActions`` answer (a pickled list of ``TimedAction``) as a (T, D) array."""
    chunk = _ActionsUnpickler(io.BytesIO(data)).load()
    if not isinstance(chunk, list) or not chunk:
        raise ValueError(f"the server answered {type(chunk).__name__}, not a list of actions")
    return np.stack([np.asarray(a.get_action(), dtype=np.float64) for a in chunk])


class LeRobotServerPolicy(ServedPolicy):
    """A policy behind LeRobot's async-inference gRPC server (``--policy lerobot_server``)."""

    Config = LeRobotServerConfig

    def __init__(self, config: LeRobotServerConfig | None = None) -> None:
        self.config = config = config or LeRobotServerConfig()
        if not config.path:
            raise PolicyError("--policy lerobot_server needs --policy-arg path=CHECKPOINT")
        if config.replan < 1 or config.actions_per_chunk < config.replan:
            raise PolicyError(
                f"--policy-arg replan={config.replan}: from 1 to actions_per_chunk "
                f"({config.actions_per_chunk})"
            )
        try:
            import grpc  # noqa: F401
            from lerobot.async_inference import helpers  # noqa: F401
        except ImportError as exc:
            raise PolicyError(
                f"LeRobot's policy server client needs grpcio ({exc}): pip install 'lerobot[async]'"
            ) from None
        self.cameras = tuple(c for c in config.cameras.split(",") if c)
        self.needs = Needs(cameras=self.cameras, image_size=config.image_size)
        self.address = f"{config.host}:{config.port}"
        self.channel: Any = None
        self.stub: Any = None
        super().__init__()
        self.timestep = 0
        self._connect()
        if config.probe:
            self._probe()

    @property
    def connected(self) -> bool:
        """Whether the gRPC channel is open."""
        return self.stub is not None

    def _unreachable(self, exc: Exception) -> str:
        import grpc

        if isinstance(exc, grpc.RpcError):
            details = f"{exc.code().name}: {exc.details()}"
        else:
            details = f"{type(exc).__name__}: {exc}"
        return f"LeRobot policy server at {self.address}: {details}"

    def features(self) -> dict[str, Any]:
        """The observation features sent (LeRobot's ``hw_to_dataset_features`` of them)."""
        from lerobot.utils.feature_utils import hw_to_dataset_features

        size = self.config.image_size
        hw: dict[str, Any] = dict.fromkeys(STATE_NAMES, float)
        hw.update({cam: (size, size, 3) for cam in self.cameras})
        return hw_to_dataset_features(hw, "observation", use_video=False)

    def _connect(self) -> None:
        """Open the channel, say Ready and have the server load the checkpoint."""
        import grpc
        from lerobot.async_inference.helpers import RemotePolicyConfig
        from lerobot.transport import services_pb2, services_pb2_grpc
        from lerobot.transport.utils import grpc_channel_options

        c = self.config
        self.channel = grpc.insecure_channel(self.address, grpc_channel_options())
        self.stub = services_pb2_grpc.AsyncInferenceStub(self.channel)
        setup = RemotePolicyConfig(c.policy_type, c.path, self.features(), c.actions_per_chunk,
                                   c.device)  # fmt: skip
        try:
            self.stub.Ready(services_pb2.Empty(), timeout=c.connect_timeout)
            self.stub.SendPolicyInstructions(
                services_pb2.PolicySetup(data=pickle.dumps(setup)), timeout=c.load_timeout
            )
        except grpc.RpcError as exc:
            self.close()
            raise PolicyError(self._unreachable(exc)) from None

    def _probe(self) -> None:
        size = self.config.image_size
        blank = {cam: np.zeros((size, size, 3), np.uint8) for cam in self.cameras}
        try:
            chunk = self._infer({**blank, "state": np.zeros(8)})
        except (ConnectionError, ValueError, pickle.UnpicklingError) as exc:
            self.close()
            raise PolicyError(f"LeRobot policy server at {self.address}: a probe: {exc}") from None
        if chunk.ndim != 2 or chunk.shape[1] != 7:
            self.close()
            raise PolicyError(
                f"LeRobot policy server at {self.address} answered a probe with actions of "
                f"shape {chunk.shape}; occbench executes (T, 7) chunks"
            )
        self.latency_ms = []

    def _infer(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        import grpc
        from lerobot.async_inference.helpers import TimedObservation
        from lerobot.transport import services_pb2
        from lerobot.transport.utils import send_bytes_in_chunks

        if self.stub is None:
            raise ConnectionError(f"not connected to {self.address}")
        raw: dict[str, Any] = {n: float(v) for n, v in zip(STATE_NAMES, observation["state"],
                                                            strict=True)}  # fmt: skip
        raw.update({cam: observation[cam] for cam in self.cameras})
        raw["task"] = self.prompt
        self.timestep += 1
        timed = TimedObservation(time.time(), self.timestep, raw, must_go=True)
        t0 = time.perf_counter()
        try:
            self.stub.SendObservations(
                send_bytes_in_chunks(pickle.dumps(timed), services_pb2.Observation),
                timeout=self.config.call_timeout,
            )
            answer = self.stub.GetActions(services_pb2.Empty(), timeout=self.config.call_timeout)
        except grpc.RpcError as exc:
            self.close()
            raise ConnectionError(f"connection lost: {self._unreachable(exc)}") from None
        if not answer.data:
            raise ValueError(f"LeRobot policy server at {self.address} returned no actions")
        chunk = read_actions(answer.data)
        self.latency_ms.append(round(1e3 * (time.perf_counter() - t0), 3))
        return chunk

    def run_info(self) -> dict[str, Any]:
        """What the manifest records: the server and what it was told to load."""
        c = self.config
        return {"server": self.address, "protocol": "lerobot-async-grpc",
                "policy_type": c.policy_type, "path": c.path, "device": c.device,
                "actions_per_chunk": c.actions_per_chunk}  # fmt: skip

    def close(self) -> None:
        """Close the channel."""
        if self.channel is not None:
            self.channel.close()
        self.channel = self.stub = None
