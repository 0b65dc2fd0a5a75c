"""Which PyBullet renderer a CALVIN replay uses, and why: chosen once, in the command's
process, and handed to every worker, so that a replay renders one way throughout.

``auto`` is EGL where PyBullet's EGL plugin loads and TinyRenderer (CPU) otherwise. The
two do not draw the same images (about 20 dB PSNR apart on CALVIN's static camera), so
a fallback is said, once, and the choice is recorded in the dataset's
``meta/occbench/replay.json``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from occbench.calvin.bullet import bullet, quiet_stdout
from occbench.calvin.errors import CalvinError
from occbench.calvin.scene import RENDERERS

DESCRIPTIONS = {"egl": "PyBullet's EGL plugin (OpenGL)", "tiny": "TinyRenderer (CPU)"}


@dataclass(frozen=True)
class RendererChoice:
    """The renderer of one replay.

    Attributes:
        name: ``egl`` or ``tiny``: what renders.
        requested: what ``--renderer`` asked for (``auto``, ``egl`` or ``tiny``).
        fallback: why ``auto`` did not get EGL ('' when it did, or was not asked to).
    """

    name: str
    requested: str
    fallback: str = ""

    def line(self) -> str:
        """The line the command prints."""
        text = f"renderer: {self.name}, {DESCRIPTIONS[self.name]}"
        if self.fallback:
            text += (
                f"; EGL was asked for (--renderer auto) but {self.fallback}: TinyRenderer's "
                "images are about 20 dB from EGL's (pass --renderer tiny to choose it)"
            )
        return text

    def as_json(self) -> dict[str, Any]:
        """Plain JSON for ``replay.json``."""
        return {**asdict(self), "description": DESCRIPTIONS[self.name]}


def egl_failure() -> str:
    """Why PyBullet's EGL plugin does not load here ('' when it does)."""
    from occbench.calvin import scene

    plugin = scene.egl_plugin()
    if plugin is None:
        return "this PyBullet was built without its EGL plugin (eglRenderer)"
    p = bullet()
    with quiet_stdout():
        cid = p.connect(p.DIRECT)
        try:
            ok = p.loadPlugin(plugin, "_eglRendererPlugin", physicsClientId=cid) >= 0
        finally:
            p.disconnect(physicsClientId=cid)
    return "" if ok else f"its EGL plugin ({plugin}) does not load (no EGL display or device)"


def choose_renderer(requested: str) -> RendererChoice:
    """What ``--renderer requested`` renders with on this machine."""
    if requested not in RENDERERS:
        raise CalvinError(f"--renderer must be one of {', '.join(RENDERERS)}, got {requested!r}")
    if requested != "auto":
        return RendererChoice(requested, requested)
    why = egl_failure()
    return RendererChoice("tiny" if why else "egl", requested, why)
