"""The CALVIN ring's picture: each scene's static view and ring views, with what each sees.

    python -m occbench.calvin.ring_picture --calvin-env ~/calvin_env --out docs/calvin_ring.png

One row per scene (A-D), in the state ``visibility.showcase_state`` sets (the robot at
its initial joints, the drawer 10 cm open, the blocks on the tabletop); each tile is
captioned with its camera, its azimuth and what ``visibility`` measures of it (the
fraction of the tabletop seen, the fewest pixels of any block, the drawer's pixels).
TinyRenderer draws it, so it is the same on every machine.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from occbench.calvin.cameras import azimuth_of, calvin_ring
from occbench.calvin.scene import SCENES, CalvinScene, load_setup
from occbench.calvin.visibility import showcase_state, visibility


def ring_rows(checkout: Path, scenes: tuple[str, ...] = SCENES, size: int = 200) -> list:
    """``contact_sheet`` rows: per scene, the static view then the ``calvin`` ring's."""
    rows = []
    for name in scenes:
        setup = load_setup(checkout, name)
        scene = CalvinScene(setup, "tiny")
        try:
            scene.restore(*showcase_state(scene))
            static = setup.static_camera
            tiles: list[tuple[str, np.ndarray]] = []
            for cam in (static, *calvin_ring(static, setup.robot_base, "calvin", size)):
                v = visibility(scene, cam)
                az = (
                    ""
                    if cam.name == "overhead"
                    else f" az {azimuth_of(static, setup.robot_base, cam.look_from):.0f}"
                )
                caption = f"{cam.name}{az}: top {v.tabletop:.0%} blk {min(v.blocks)} drw {v.drawer}"
                tiles.append((caption, scene.render(cam)))
        finally:
            scene.close()
        rows.append((f"scene {name} (azimuth 0: the robot's side, clockwise from above)", tiles))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Write the picture."""
    from occbench.viz import contact_sheet

    ap = argparse.ArgumentParser(prog="python -m occbench.calvin.ring_picture")
    ap.add_argument("--calvin-env", type=Path, required=True, help="your calvin_env checkout")
    ap.add_argument("--out", type=Path, default=Path("docs/calvin_ring.png"))
    args = ap.parse_args(argv)
    path = contact_sheet(ring_rows(args.calvin_env), args.out)
    from PIL import Image

    # 256 colours (octree keeps the red and pink blocks apart): a quarter of the bytes
    sheet = Image.open(path).convert("RGB")
    sheet.quantize(256, Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(
        path, optimize=True
    )
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
