import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from occbench.libero import assets, data, look

needs_assets = pytest.mark.skipif(not assets.available(), reason="LIBERO's assets not installed")


def test_presets_and_pairs():
    assert look.parse("libero") == look.Look(True, 4, 1.0, 0)
    custom = look.parse("mesh_detail=0.5, reflections=1")
    assert custom.mesh_detail == 0.5 and custom.reflections and custom.texture_size == 512
    with pytest.raises(look.LookError, match="OCCBENCH_LIBERO_LOOK"):
        look.parse("detail=0.5")


def test_apply_edits_only_what_is_drawn(tmp_path, monkeypatch):
    monkeypatch.setattr(look, "decimated", lambda src, detail: tmp_path / f"small_{src.name}")
    root = ET.fromstring(
        """<mujoco><visual><quality offsamples="4"/></visual><asset>
        <material name="shiny" reflectance="0.5"/>
        <mesh name="vis" file="/x/vis.msh"/><mesh name="col" file="/x/col.stl"/>
        </asset><worldbody>
        <geom type="mesh" mesh="vis" contype="0" conaffinity="0" group="1"/>
        <geom type="mesh" mesh="col" group="0"/>
        </worldbody></mujoco>"""
    )
    look.apply(root, look.Look(reflections=False, multisample=0, mesh_detail=0.25, texture_size=0))
    assert root.find("visual/quality").get("offsamples") == "0"
    assert root.find("asset/material").get("reflectance") == "0"
    files = {m.get("name"): m.get("file") for m in root.iter("mesh")}
    assert files == {"vis": str(tmp_path / "small_vis.msh"), "col": "/x/col.stl"}


@needs_assets
def test_decimation_keeps_a_quarter_and_the_texture_coordinates(tmp_path, monkeypatch):
    monkeypatch.setenv(look.CACHE_ENV_VAR, str(tmp_path))
    src = (
        assets.assets_root() / "scenes/kitchen_background_pot/visual/kitchen_background_pot_vis.msh"
    )
    pos, uv, _, faces = look._read_mesh(src)
    out = look.decimated(src, 0.25)
    assert out.is_relative_to(tmp_path) and out.suffix == ".obj"
    spec = mujoco.MjSpec()
    mesh = spec.add_mesh()
    mesh.name, mesh.file = "m", str(out)
    model = spec.compile()
    kept = model.mesh_facenum[0]
    assert 0.2 * len(faces) < kept < 0.45 * len(faces)
    t0, nt = model.mesh_texcoordadr[0], model.mesh_texcoordnum[0]
    new_uv = model.mesh_texcoord[t0 : t0 + nt]
    # every uv of the decimated mesh is one of the original's (vertices keep their own)
    original = {tuple(np.round(u, 4)) for u in uv}
    found = sum(tuple(np.round(u, 4)) in original for u in new_uv[:500])
    assert found >= 0.98 * min(500, len(new_uv))  # (a few differ in the 4th decimal)
    assert look.decimated(src, 0.25) == out  # cached


@needs_assets
@pytest.mark.skipif(not data.available(), reason="LIBERO's data missing")
def test_every_look_has_the_same_physics(monkeypatch):
    from occbench.env import OccEnv

    path = next(p for p in data.bddl_files("libero_90") if p.stem.startswith("KITCHEN_SCENE1_put"))
    trajectories = []
    for name in ("libero", "default"):
        monkeypatch.setenv(look.ENV_VAR, name)
        env = OccEnv(path, cameras=(), provider="libero")
        env.reset(seed=3)
        action = np.zeros(7)
        action[[0, 6]] = 0.5, -1.0
        for _ in range(10):
            env.step(action)
        trajectories.append(env.get_state())
        env.close()
    np.testing.assert_array_equal(trajectories[0], trajectories[1])


def test_cached_file_names_do_not_depend_on_where_the_assets_are(tmp_path):
    """The cached mesh's name is in the model's XML: two installs must give one model hash."""
    from occbench.libero import look

    a, b = tmp_path / "a" / "mesh.obj", tmp_path / "elsewhere" / "deeper" / "mesh.obj"
    for p in (a, b):
        p.parent.mkdir(parents=True)
        p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    assert look._key(a, 0.25, 2000) == look._key(b, 0.25, 2000)
    b.write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")  # other bytes: another file
    assert look._key(a, 0.25, 2000) != look._key(b, 0.25, 2000)
