"""Headless Chromium driven through its DevTools protocol (test helper, no extra package).

Chromium is started with the flags this machine's closed network needs (no first-run,
no background networking, no component updates, no sync, no QUIC) and a fresh
profile; pages are driven over the DevTools websocket with ``websockets`` (a viser
dependency): navigate, evaluate JavaScript, take screenshots.
"""

from __future__ import annotations

import base64
import io
import itertools
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",  # WebGL in software: the 3D canvas draws without a GPU
    "--window-size=1280,800",
    "--remote-debugging-port=0",
)
INSTALL_HINT = (
    "Chromium is not installed: run `make system-deps-test` as root "
    "(apt-get install --no-install-recommends chromium)"
)


def find_chromium() -> str | None:
    """The Chromium binary, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Chromium:
    """One headless Chromium with one page; ``close()`` ends it and removes its profile."""

    def __init__(self, binary: str, timeout_s: float = 30.0) -> None:
        from websockets.sync.client import connect

        self.profile = Path(tempfile.mkdtemp(prefix="occbench_chromium_"))
        self.proc = subprocess.Popen(
            [binary, *FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        port_file = self.profile / "DevToolsActivePort"
        end = time.monotonic() + timeout_s
        while not port_file.is_file() or not port_file.read_text().strip():
            if time.monotonic() > end or self.proc.poll() is not None:
                self.close()
                raise RuntimeError("Chromium did not open its DevTools port")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        targets = self._json(port, "/json/list")
        page = next(t for t in targets if t["type"] == "page")
        self.ws = connect(page["webSocketDebuggerUrl"], max_size=None)
        self._ids = itertools.count(1)
        self.call("Page.enable")
        self.call("Runtime.enable")

    @staticmethod
    def _json(port: int, path: str) -> Any:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10) as r:
            return json.loads(r.read())

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        """Send one DevTools command and return its result (events in between are skipped)."""
        i = next(self._ids)
        self.ws.send(json.dumps({"id": i, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv(timeout=60))
            if message.get("id") == i:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})

    def goto(self, url: str) -> None:
        """Navigate and wait for the load event's document to be ready."""
        self.call("Page.navigate", url=url)
        self.wait_for("document.readyState === 'complete'")

    def eval(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page."""
        result = self.call(
            "Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True
        )
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout_s: float = 60.0) -> Any:
        """Poll a JavaScript expression until it is truthy; its value."""
        end = time.monotonic() + timeout_s
        while True:
            value = self.eval(expression)
            if value:
                return value
            if time.monotonic() > end:
                raise TimeoutError(f"{expression!r} still false after {timeout_s} s")
            time.sleep(0.25)

    def text(self) -> str:
        """The page's visible text."""
        return str(self.eval("document.body ? document.body.innerText : ''"))

    def click_button(self, label: str) -> None:
        """Click the page's button whose text is ``label``."""
        found = self.eval(
            "(() => { const b = [...document.querySelectorAll('button')]"
            f".find(e => e.innerText.trim() === {json.dumps(label)});"
            " if (!b) return false; b.click(); return true; })()"
        )
        if not found:
            raise LookupError(f"no button {label!r} on the page")

    def set_checkbox(self, label: str, checked: bool = True) -> None:
        """Click the checkbox labelled ``label`` (the nearest one around it) unless it is set."""
        found = self.eval(
            "(() => { const box = 'input[type=checkbox]';"
            " const t = [...document.querySelectorAll('*')].find(e => !e.children.length"
            f" && e.innerText && e.innerText.trim() === {json.dumps(label)});"
            " let e = t; while (e && !e.querySelector(box)) e = e.parentElement;"
            " if (!e) return false; const b = e.querySelector(box);"
            f" if (b.checked !== {json.dumps(checked)}) b.click(); return true; }})()"
        )
        if not found:
            raise LookupError(f"no checkbox {label!r} on the page")

    def screenshot(self, path: Path) -> np.ndarray:
        """Save a PNG of the page at ``path``; the image as an (H, W, 3) array."""
        from PIL import Image

        data = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))

    def close(self) -> None:
        """End Chromium and remove its profile."""
        ws = getattr(self, "ws", None)
        if ws is not None:
            ws.close()
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        shutil.rmtree(self.profile, ignore_errors=True)


def canvas_pixels(image: np.ndarray) -> dict[str, float]:
    """How much a screenshot shows: distinct colours and the spread of its pixels."""
    flat = image.reshape(-1, 3)
    colours = len(np.unique(flat[:: max(1, len(flat) // 200_000)], axis=0))
    return {"colours": float(colours), "std": float(flat.std())}
