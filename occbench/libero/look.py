"""How LIBERO's world is drawn: reflections, multisampling, mesh detail, texture size.

On a CPU (llvmpipe) a frame of LIBERO's world costs its triangles, its passes
(multisampling, reflections) and its texels. A :class:`Look` says which of those to
keep; :func:`apply` edits a built model's XML accordingly. Only what is drawn
changes: decimated meshes and smaller textures replace only meshes used by visual
geoms (no contact, no mass), so the physics and every state are the same in every look.

Decimated meshes (``fast-simplification``, quadric edge collapse, seams kept) and
downscaled textures (Pillow) are cached under ``OCCBENCH_CACHE`` (default
``~/.cache/occbench``) by :func:`prepare`, which ``make setup`` runs; a missing cache
entry is made on first use.

The look is chosen by ``OCCBENCH_LIBERO_LOOK``: a preset name (``default``,
``libero``) or ``key=value`` pairs over the default (``mesh_detail=0.25,texture_size=256``).
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, fields, replace
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from occbench.libero.errors import LookError

ENV_VAR = "OCCBENCH_LIBERO_LOOK"
"""Environment variable naming the look (a preset, or ``key=value`` pairs)."""
CACHE_ENV_VAR = "OCCBENCH_CACHE"
CACHE_VERSION = "look-v2"
MIN_FACES = 2000
"""Meshes with fewer triangles are kept as they are; larger ones keep at least this many."""


@dataclass(frozen=True)
class Look:
    """What of LIBERO's look to draw.

    Attributes:
        reflections: keep the materials' reflectance (an extra pass per reflective plane).
        multisample: MSAA samples of the offscreen buffer (LIBERO: 4; 0: off).
        mesh_detail: fraction of each visual mesh's triangles kept (1.0: as shipped).
        texture_size: largest texture side in texels (0: as shipped).
    """

    reflections: bool = False
    multisample: int = 0
    mesh_detail: float = 0.25
    texture_size: int = 512


PRESETS = {
    "default": Look(),
    "libero": Look(reflections=True, multisample=4, mesh_detail=1.0, texture_size=0),
}
"""Named looks: ``libero`` is LIBERO's own, ``default`` occbench's (see the README)."""


def parse(text: str) -> Look:
    """A look from a preset name or ``key=value`` pairs over the default."""
    text = text.strip()
    if text in PRESETS:
        return PRESETS[text]
    look = PRESETS["default"]
    types = {f.name: f.type for f in fields(Look)}
    for item in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = item.partition("=")
        if not sep or key not in types:
            raise LookError(
                f"{ENV_VAR}={text!r}: {item!r} is not a preset ({', '.join(PRESETS)}) "
                f"or key=value with a key of {', '.join(types)}"
            )
        kind = types[key]
        parsed: object
        if kind in (bool, "bool"):
            parsed = value.lower() in ("1", "true", "yes", "on")
        elif kind in (int, "int"):
            parsed = int(value)
        else:
            parsed = float(value)
        look = replace(look, **{key: parsed})
    return look


def current() -> Look:
    """The look ``OCCBENCH_LIBERO_LOOK`` names (the default when unset)."""
    return parse(os.environ.get(ENV_VAR, "default"))


def cache_root() -> Path:
    """Where decimated meshes and downscaled textures are kept."""
    base = os.environ.get(CACHE_ENV_VAR) or Path.home() / ".cache" / "occbench"
    return Path(base) / CACHE_VERSION


# -- applying a look to a model ------------------------------------------------------


def apply(root: ET.Element, look: Look | None = None) -> None:
    """Edit a whole model's XML (``<mujoco>``) for ``look`` (default: :func:`current`)."""
    look = look or current()
    visual = root.find("visual")
    if visual is not None:
        quality = visual.find("quality")
        if quality is not None:
            quality.set("offsamples", str(look.multisample))
    asset = root.find("asset")
    if asset is None:
        return
    if not look.reflections:
        for material in asset.iter("material"):
            if float(material.get("reflectance", "0")) > 0:
                material.set("reflectance", "0")
    if look.mesh_detail < 1.0:
        visual_only = _visual_only_meshes(root)
        for mesh in asset.iter("mesh"):
            src = mesh.get("file")
            if src and mesh.get("name") in visual_only:
                mesh.set("file", str(decimated(Path(src), look.mesh_detail)))
    if look.texture_size > 0:
        for texture in asset.iter("texture"):
            src = texture.get("file")
            if src:
                texture.set("file", str(downscaled(Path(src), look.texture_size)))


def _visual_only_meshes(root: ET.Element) -> set[str]:
    """Meshes that only geoms without contact use (so they give no contact and no mass)."""
    used: dict[str, bool] = {}
    for geom in root.iter("geom"):
        mesh = geom.get("mesh")
        if mesh is None:
            continue
        visual = geom.get("contype") == "0" and geom.get("conaffinity") == "0"
        used[mesh] = used.get(mesh, True) and visual
    return {name for name, only_visual in used.items() if only_visual}


def _key(src: Path, *parts: object) -> str:
    """A cache key from the source file's bytes (not its path) and the settings.

    The cached file's name ends up in the model's XML, so a key from the install path
    would give every install its own model hash and refuse the shipped init states.
    """
    stat = src.stat()
    text = "|".join([_content_sha256(str(src.resolve()), stat.st_size, stat.st_mtime_ns),
                     *map(str, parts)])  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@lru_cache(maxsize=4096)
def _content_sha256(path: str, size: int, mtime_ns: int) -> str:
    """sha256 of a file's bytes (memoised per path, size and modification time)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# -- meshes ---------------------------------------------------------------------------


def decimated(src: Path, detail: float) -> Path:
    """A cached copy of mesh ``src`` keeping ``detail`` of its triangles (an OBJ file).

    A mesh of fewer than :data:`MIN_FACES` triangles is left as it is.
    """
    if _face_count(src) <= MIN_FACES:
        return src
    out = cache_root() / "meshes" / f"{src.stem}-{_key(src, detail, MIN_FACES)}.obj"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        text = _decimate(src, detail)
        tmp = out.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(text)
        tmp.replace(out)
    return out


def _face_count(src: Path) -> int:
    """Triangles of a mesh file (a legacy ``.msh`` header is read without MuJoCo)."""
    if src.suffix == ".msh":
        header = np.fromfile(src, dtype=np.int32, count=4)
        return int(header[3])
    return len(_read_mesh(src)[3])


def _read_mesh(src: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A mesh as MuJoCo reads it, welded: positions (n, 3), uvs (n, 2), normals, faces.

    Positions and normals are in the file's frame (MuJoCo's centring undone); uvs are
    as MuJoCo draws them. Corners with the same position and uv are one vertex, its
    normal the mean of theirs.
    """
    spec = mujoco.MjSpec()
    mesh = spec.add_mesh()
    mesh.name = "m"
    mesh.file = str(src)
    try:
        model = spec.compile()
    except Exception as exc:
        raise LookError(f"{src}: MuJoCo cannot read this mesh ({exc})") from exc
    v0, nv = model.mesh_vertadr[0], model.mesh_vertnum[0]
    f0, nf = model.mesh_faceadr[0], model.mesh_facenum[0]
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.mesh_quat[0])
    rot = rot.reshape(3, 3)
    verts = model.mesh_vert[v0 : v0 + nv] @ rot.T + model.mesh_pos[0]
    faces = model.mesh_face[f0 : f0 + nf]
    n0 = model.mesh_normaladr[0]
    normals = model.mesh_normal[n0 : n0 + model.mesh_normalnum[0]] @ rot.T
    facenormals = model.mesh_facenormal[f0 : f0 + nf]
    t0, nt = model.mesh_texcoordadr[0], model.mesh_texcoordnum[0]
    if t0 >= 0 and nt > 0:
        uvs = model.mesh_texcoord[t0 : t0 + nt]
        faceuvs = model.mesh_facetexcoord[f0 : f0 + nf]
    else:
        uvs = np.zeros((1, 2))
        faceuvs = np.zeros_like(faces)
    # weld corners that share position and uv (LIBERO's .msh files store every corner
    # apart); uv seams stay apart, so they are borders that the decimation keeps
    corner_pos = verts[faces].reshape(-1, 3)
    corner_uv = uvs[faceuvs].reshape(-1, 2)
    corner_nrm = normals[facenormals].reshape(-1, 3)
    key = np.concatenate([np.round(corner_pos, 6), np.round(corner_uv, 6)], axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    nrm = np.zeros((len(first), 3))
    np.add.at(nrm, inverse, corner_nrm)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    return corner_pos[first], corner_uv[first], nrm, inverse.reshape(-1, 3)


def _decimate(src: Path, detail: float) -> str:
    import fast_simplification

    pos, uv, nrm, faces = _read_mesh(src)
    target = max(int(detail * len(faces)), MIN_FACES)
    if target < len(faces):
        _, _, collapses = fast_simplification.simplify(
            pos.astype(np.float64),
            faces.astype(np.int32),
            target_count=target,
            return_collapses=True,
            preserve_border=True,
        )
        _, new_faces, mapping = fast_simplification.replay_simplification(
            pos.astype(np.float32), faces.astype(np.int32), collapses
        )
        survivors = np.ones(len(pos), dtype=bool)
        survivors[np.asarray(collapses, dtype=np.int64)[:, 1]] = False
        keep = np.full(int(mapping.max()) + 1, -1, dtype=np.int64)
        idx = np.flatnonzero(survivors)
        keep[mapping[idx]] = idx
        # every vertex of the decimated mesh is a surviving original corner: its uv and
        # normal stay its own
        pos, uv, nrm, faces = pos[keep], uv[keep], nrm[keep], np.asarray(new_faces)
    return _obj_text(pos, uv, nrm, faces)


def _obj_text(pos: np.ndarray, uv: np.ndarray, nrm: np.ndarray, faces: np.ndarray) -> str:
    # MuJoCo flips an OBJ file's v coordinate when it reads it: write 1 - v
    lines = [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in pos]
    lines += [f"vt {u:.7g} {1.0 - v:.7g}" for u, v in uv]
    lines += [f"vn {x:.6g} {y:.6g} {z:.6g}" for x, y, z in nrm]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}/{i + 1}" for i in face) for face in faces]
    return "\n".join(lines) + "\n"


# -- textures -------------------------------------------------------------------------


def downscaled(src: Path, size: int) -> Path:
    """A cached copy of texture ``src`` whose larger side is at most ``size`` texels."""
    from PIL import Image

    with Image.open(src) as image:
        if max(image.size) <= size:
            return src
        out = cache_root() / "textures" / f"{src.stem}-{_key(src, size)}.png"
        if not out.is_file():
            out.parent.mkdir(parents=True, exist_ok=True)
            scale = size / max(image.size)
            small = image.resize(
                (max(1, round(image.size[0] * scale)), max(1, round(image.size[1] * scale))),
                Image.Resampling.LANCZOS,
            )
            tmp = out.with_suffix(f".tmp{os.getpid()}.png")
            small.save(tmp)
            tmp.replace(out)
    return out


# -- the install-time cache ---------------------------------------------------------------


def _visual_mesh_files(xml: Path) -> set[Path]:
    """Mesh files that an XML's contact-free geoms use (resolved against its meshdir)."""
    root = ET.parse(xml).getroot()
    compiler = root.find("compiler")
    mesh_dir = xml.parent / (compiler.get("meshdir", "") if compiler is not None else "")
    files = {
        m.get("name") or Path(m.get("file", "")).stem: mesh_dir / m.get("file")
        for m in root.iter("mesh")
        if m.get("file")
    }
    visual = _visual_only_meshes(root)
    return {files[name].resolve() for name in visual if name in files}


def prepare(look: Look | None = None, progress: bool = True) -> int:
    """Decimate every visual mesh of LIBERO's assets and the robot for ``look``; the count.

    ``make setup`` runs this once (``python -m occbench.libero.look``), so no env pays for
    it; what it misses (a mesh another XML uses) is made on first use.
    """
    import robosuite

    from occbench.libero import assets
    from occbench.progress import tqdm

    look = look or current()
    if look.mesh_detail >= 1.0:
        return 0
    robot_dir = Path(robosuite.__file__).parent / "models" / "assets"
    xmls = [*assets.assets_root().rglob("*.xml")]
    xmls += [robot_dir / "robots" / "panda" / "robot.xml"]
    xmls += [
        robot_dir / "grippers" / "panda_gripper.xml",
        robot_dir / "bases" / "rethink_mount.xml",
    ]
    meshes = sorted({m for xml in xmls if xml.is_file() for m in _visual_mesh_files(xml)})
    done = 0
    for mesh in tqdm(meshes, desc="decimating LIBERO's meshes", disable=not progress):
        if mesh.is_file():
            decimated(mesh, look.mesh_detail)
            done += 1
    return done


def main() -> int:
    """``python -m occbench.libero.look``: fill the decimated-mesh cache for the current look."""
    from occbench.libero import assets

    if not assets.available():
        print("LIBERO's assets are not installed: nothing to prepare")
        return 0
    count = prepare()
    print(f"{count} meshes decimated for look {current()} in {cache_root()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
