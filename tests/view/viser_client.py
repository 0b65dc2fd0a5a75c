"""A minimal viser client for tests: connects like a browser tab and reads every message."""

from __future__ import annotations

import threading
import time


class ViserClient(threading.Thread):
    """Reads (and counts) every message the server sends to one connected tab."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        import viser
        from websockets.sync.client import connect

        self.ws = connect(
            f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None
        )
        self.messages = 0
        self.bytes = 0
        self.start()
        self.send_camera()

    def send_camera(self) -> None:
        """Report a viewer camera: viser counts a tab as connected from its first one."""
        import msgspec
        from viser import _messages

        message = _messages.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0),
            position=(1.5, 0.0, 1.5),
            fov=1.0,
            near=0.01,
            far=100.0,
            image_height=480,
            image_width=640,
            look_at=(0.0, 0.0, 0.9),
            up_direction=(0.0, 0.0, 1.0),
        )
        self.ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def run(self) -> None:
        try:
            for message in self.ws:
                self.messages += 1
                self.bytes += len(message)
        except Exception:  # noqa: BLE001  (closed)
            pass

    def settle(self, quiet_s: float = 0.3, limit_s: float = 10.0) -> None:
        """Wait until nothing arrived for ``quiet_s``."""
        end = time.monotonic() + limit_s
        last = -1
        while last != self.messages and time.monotonic() < end:
            last = self.messages
            time.sleep(quiet_s)

    def close(self) -> None:
        """Leave, like closing the tab."""
        self.ws.close()
