"""A policy served by openpi's websocket policy server (pi0, pi0-FAST, pi0.5...), as a client.

openpi's protocol (``openpi_client.websocket_client_policy``): on connect the server
sends its metadata (msgpack); the client then sends one observation dict per call
(msgpack with numpy arrays, ``msgpack_numpy``) and gets ``{"actions": (T, 7) chunk,
...}`` back, or a text frame holding the server's traceback. As openpi's LIBERO example
(``examples/libero/main.py``) does, the observation is the agent view and the wrist at
224 x 224 (``image_key``, ``wrist_key``), the 8-D state (eef position, axis-angle,
gripper fingers: occbench's ``state`` is that) and the instruction (``prompt``), and
the first ``replan`` actions of each chunk run open loop (5). LIBERO's example rotates
robosuite's frames by 180 degrees, i.e. occbench's upright frame mirrored left to right:
the ``libero`` conventions (``conventions=occbench`` sends upright frames).

The client connects when it is built: a server that is not there, or answers the
handshake or a probe observation wrongly, is refused then, before any episode. Each
call's round trip is timed (``latency_ms`` in the episode's record, summarised in
``summary.json``); the server's metadata goes into the run's manifest. A connection lost
during an episode costs that episode; if the server is still gone at the next episode
the run stops, and ``occbench score --resume`` finishes it once the server is back.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.policies.servers import msgpack_numpy
from occbench.policies.servers.client import ServedPolicy


@dataclass(frozen=True)
class OpenpiConfig:
    """Where openpi's server is and what it is sent; every default of the client is here.

    Attributes:
        host: the server's host name or address, or a ``ws://`` / ``wss://`` URI.
        port: its port (0: none, the URI in ``host`` has it).
        replan: actions of each returned chunk executed open loop before the next call
            (openpi's LIBERO example: 5).
        image_key: the observation key of the agent-view image.
        wrist_key: the key of the wrist image (empty: no wrist image is sent).
        state_key: the key of the 8-D state (empty: not sent).
        prompt_key: the key of the instruction.
        image_size: side of the square images sent (openpi's ``resize_size``, 224).
        render_size: side at which occbench renders them before resizing (LIBERO's 256).
        conventions: image orientation, a registered convention: ``libero`` (as openpi's
            LIBERO example sends them) or ``occbench`` (upright).
        instruction: the prompt (empty: the task's own language).
        probe: send one blank observation when connecting and refuse a server whose
            answer is not ``{"actions": (T, 7)}``.
        connect_timeout: seconds the handshake may take.
        api_key: sent as ``Authorization: Api-Key ...`` when given (openpi's client does).
    """

    host: str = "localhost"
    port: int = 8000
    replan: int = 5
    image_key: str = "observation/image"
    wrist_key: str = "observation/wrist_image"
    state_key: str = "observation/state"
    prompt_key: str = "prompt"
    image_size: int = 224
    render_size: int = 256
    conventions: str = "libero"
    instruction: str = ""
    probe: bool = True
    connect_timeout: float = 10.0
    api_key: str = ""


def server_uri(host: str, port: int) -> str:
    """``ws://host:port`` (a ``ws://``/``wss://`` host is kept, ``port`` 0 adds none)."""
    uri = host if host.startswith(("ws://", "wss://")) else f"ws://{host}"
    return f"{uri}:{port}" if port else uri


def fit(image: np.ndarray, size: int) -> np.ndarray:
    """A square frame resized to ``size`` (bilinear, as openpi's ``resize_with_pad``)."""
    if image.shape[:2] == (size, size):
        return image
    from PIL import Image

    return np.asarray(Image.fromarray(image).resize((size, size), Image.BILINEAR))


def jsonable(value: Any) -> Any:
    """Msgpack data as JSON data (bytes as text, arrays as lists) for the manifest."""
    if isinstance(value, Mapping):
        return {str(jsonable(k)): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bytes, bytearray)):
        return bytes(value).decode(errors="replace")
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


class OpenpiPolicy(ServedPolicy):
    """A policy behind openpi's websocket policy server (``--policy openpi``)."""

    Config = OpenpiConfig

    def __init__(self, config: OpenpiConfig | None = None) -> None:
        from occbench.dataset import conventions

        self.config = config = config or OpenpiConfig()
        if config.replan < 1:
            raise PolicyError(f"--policy-arg replan={config.replan}: at least 1 action a call")
        for name in ("image_size", "render_size"):
            if not 1 <= getattr(config, name) <= 2048:
                raise PolicyError(f"--policy-arg {name}={getattr(config, name)}: 1 to 2048")
        try:
            self.conventions = conventions.get(config.conventions)
        except conventions.ConventionsError as exc:
            raise PolicyError(str(exc)) from None
        cameras = ("agentview", "wrist") if config.wrist_key else ("agentview",)
        self.needs = Needs(cameras=cameras, image_size=config.render_size)
        self.uri = server_uri(config.host, config.port)
        super().__init__()
        self.ws: Any = None
        try:
            self.metadata = self._connect()
            if config.probe:
                self._probe()
        except OSError as exc:
            raise PolicyError(self._unreachable(exc)) from None

    # -- the connection ---------------------------------------------------------------

    @property
    def connected(self) -> bool:
        """Whether the websocket is open."""
        return self.ws is not None

    def _unreachable(self, exc: BaseException) -> str:
        return f"openpi server at {self.uri} is not reachable: {type(exc).__name__}: {exc}"

    def _connect(self) -> dict[str, Any]:
        """Open the websocket and read the server's metadata (a map), or PolicyError."""
        from websockets.exceptions import WebSocketException
        from websockets.sync.client import connect

        key = self.config.api_key
        headers = {"Authorization": f"Api-Key {key}"} if key else None
        try:
            self.ws = connect(
                self.uri,
                compression=None,
                max_size=None,
                open_timeout=self.config.connect_timeout,
                additional_headers=headers,
            )
            first = self.ws.recv(timeout=self.config.connect_timeout)
        except (WebSocketException, TimeoutError) as exc:
            self.close()
            raise PolicyError(self._unreachable(exc)) from None
        try:
            metadata = msgpack_numpy.unpackb(first) if isinstance(first, bytes) else None
        except Exception:  # noqa: BLE001  (any undecodable frame is the same refusal)
            metadata = None
        if not isinstance(metadata, dict):
            self.close()
            raise PolicyError(
                f"openpi server at {self.uri} answered the handshake with "
                f"{str(first)[:60]!r}, not its metadata (a msgpack map): is it an openpi "
                "policy server?"
            )
        return metadata

    def _probe(self) -> None:
        """One blank observation: refuse a server whose answer is not an action chunk."""
        blank = {
            "agentview": np.zeros((self.config.render_size,) * 2 + (3,), np.uint8),
            "wrist": np.zeros((self.config.render_size,) * 2 + (3,), np.uint8),
            "state": np.zeros(8),
        }
        try:
            chunk = self._infer(blank)
        except (RuntimeError, ValueError, ConnectionError) as exc:
            self.close()
            raise PolicyError(
                f"openpi server at {self.uri} answered a probe wrongly: {exc}"
            ) from None
        if chunk.ndim != 2 or chunk.shape[1] != 7 or len(chunk) == 0:
            self.close()
            raise PolicyError(
                f"openpi server at {self.uri} answered a probe with actions of shape "
                f"{chunk.shape}; occbench executes (T, 7) chunks"
            )
        self.latency_ms = []

    def _request(self, observation: dict[str, np.ndarray]) -> dict[str, Any]:
        c, conv = self.config, self.conventions
        request: dict[str, Any] = {
            c.image_key: fit(conv.present(observation["agentview"]), c.image_size),
            c.prompt_key: self.prompt,
        }
        if c.wrist_key:
            request[c.wrist_key] = fit(conv.present(observation["wrist"]), c.image_size)
        if c.state_key:
            request[c.state_key] = np.asarray(observation["state"], dtype=np.float64)
        return request

    def _infer(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """One call: the observation out, the chunk back, the round trip timed."""
        from websockets.exceptions import ConnectionClosed

        if self.ws is None:
            raise ConnectionError(f"not connected to {self.uri}")
        t0 = time.perf_counter()
        try:
            self.ws.send(msgpack_numpy.packb(self._request(observation)))
            answer = self.ws.recv()
        except ConnectionClosed as exc:
            self.close()
            raise ConnectionError(
                f"connection to openpi server at {self.uri} lost: {exc}"
            ) from None
        if isinstance(answer, str):  # openpi's server sends its traceback as text, then closes
            self.close()
            last = answer.strip().splitlines()[-1] if answer.strip() else "(empty)"
            raise RuntimeError(f"openpi server at {self.uri} failed: {last}")
        reply = msgpack_numpy.unpackb(answer)
        self.latency_ms.append(round(1e3 * (time.perf_counter() - t0), 3))
        if not isinstance(reply, dict) or "actions" not in reply:
            keys = sorted(map(str, reply)) if isinstance(reply, dict) else type(reply).__name__
            raise ValueError(f"openpi server at {self.uri} answered {keys}, without 'actions'")
        return np.asarray(reply["actions"])

    # -- the policy (reset, act, episode_extra: ServedPolicy) ---------------------

    def run_info(self) -> dict[str, Any]:
        """What the manifest records: the server and the metadata it sent."""
        return {"server": self.uri, "protocol": "openpi-websocket",
                "metadata": jsonable(self.metadata)}  # fmt: skip

    def close(self) -> None:
        """Close the connection."""
        if self.ws is not None:
            try:
                self.ws.close()
            except Exception:  # noqa: BLE001  (closing a broken socket)
                pass
            self.ws = None
