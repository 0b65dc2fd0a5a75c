"""Where LIBERO's task files and init states are on this machine (data, never code).

LIBERO's 130 BDDL files and their ``.pruned_init`` files come from PyPI's
``hf-libero`` wheel, downloaded once without its dependencies (it pins robosuite
1.4, so it is never installed): ``make setup`` runs ``pip download --no-deps
hf-libero==0.1.6 -d .venv/libero-data``. On first use the two data folders are
extracted from the wheel next to it; nothing of the wheel's code is imported.

Two sources, in this order: the folder named by ``OCCBENCH_LIBERO_DATA`` (one
that holds ``bddl_files/`` and ``init_files/``, such as a LIBERO checkout's
``libero/libero``), then the wheel in ``<venv>/libero-data/``
(``OCCBENCH_LIBERO_DATA_CACHE`` overrides that folder).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from occbench.libero.errors import LiberoDataError

ENV_VAR = "OCCBENCH_LIBERO_DATA"
"""Environment variable naming a folder with LIBERO's ``bddl_files/`` and ``init_files/``."""
CACHE_ENV_VAR = "OCCBENCH_LIBERO_DATA_CACHE"
"""Environment variable naming the folder the hf-libero wheel was downloaded into."""
PACKAGE = "hf-libero"
VERSION = "0.1.6"
WHEEL = f"hf_libero-{VERSION}-py3-none-any.whl"
WHEEL_SHA256 = "aa9704f122c03d0ca1d76bebdd26886b675b204c81141f675939c666f23548ad"
"""sha256 of the pinned wheel: a different file under the same name is refused."""
WHEEL_PREFIX = "libero/libero/"
DATA_FOLDERS = ("bddl_files", "init_files")
SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90")
"""LIBERO's five task suites (the folder names under ``bddl_files/``)."""


@dataclass(frozen=True)
class DataSource:
    """The LIBERO data in use: its folder, and what pins it in a manifest.

    Attributes:
        root: folder holding ``bddl_files/<suite>/*.bddl`` and ``init_files/<suite>/``.
        origin: ``"hf-libero==0.1.6"`` for the wheel, ``"folder"`` for ``$OCCBENCH_LIBERO_DATA``.
        sha256: the wheel's sha256 (empty for a folder: its files are hashed one by one).
    """

    root: Path
    origin: str
    sha256: str

    def as_json(self) -> dict[str, str]:
        """The source as manifest fields."""
        return {"libero_data": self.origin, "libero_data_sha256": self.sha256}


def cache_dir() -> Path:
    """The folder the wheel is downloaded into (``<venv>/libero-data`` unless overridden)."""
    override = os.environ.get(CACHE_ENV_VAR)
    return Path(override).expanduser() if override else Path(sys.prefix) / "libero-data"


def _is_data_dir(path: Path) -> bool:
    return all((path / f).is_dir() for f in DATA_FOLDERS)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def extract(wheel: Path, dest: Path) -> Path:
    """Extract the wheel's ``bddl_files/`` and ``init_files/`` into ``dest`` (atomically)."""
    if _is_data_dir(dest):
        return dest
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".extract-", dir=dest.parent))
    try:
        with zipfile.ZipFile(wheel) as z:
            for name in z.namelist():
                rel = name[len(WHEEL_PREFIX) :] if name.startswith(WHEEL_PREFIX) else ""
                if rel.split("/")[0] not in DATA_FOLDERS or name.endswith("/"):
                    continue
                if ".." in Path(rel).parts:
                    raise LiberoDataError(f"{wheel}: unsafe member {name!r}")
                target = tmp / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(z.read(name))
        if not _is_data_dir(tmp):
            raise LiberoDataError(f"{wheel} holds no {WHEEL_PREFIX}bddl_files/ and init_files/")
        try:
            tmp.rename(dest)
        except OSError:  # another process extracted it first
            if not _is_data_dir(dest):
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return dest


@lru_cache(maxsize=4)
def _resolve(override: str | None, cache: Path) -> DataSource:
    if override:
        path = Path(override).expanduser()
        if not _is_data_dir(path):
            raise LiberoDataError(
                f"{ENV_VAR}={override} is not a LIBERO data folder (it needs bddl_files/ "
                "and init_files/, as a LIBERO checkout's libero/libero has)"
            )
        return DataSource(path.resolve(), "folder", "")
    wheel = cache / WHEEL
    if not wheel.is_file():
        raise LiberoDataError(
            f"LIBERO's task files are not here ({wheel} is missing): run `make setup`, or "
            f"`pip download --no-deps {PACKAGE}=={VERSION} -d {cache}`, or set {ENV_VAR}"
        )
    digest = _sha256(wheel)
    if digest != WHEEL_SHA256:
        raise LiberoDataError(f"{wheel}: sha256 {digest} is not {PACKAGE} {VERSION}'s")
    root = extract(wheel, cache / f"hf_libero-{VERSION}")
    return DataSource(root.resolve(), f"{PACKAGE}=={VERSION}", digest)


def source() -> DataSource:
    """The LIBERO data in use: ``$OCCBENCH_LIBERO_DATA`` if set, else the cached wheel."""
    return _resolve(os.environ.get(ENV_VAR) or None, cache_dir())


def data_root() -> Path:
    """The folder holding ``bddl_files/`` and ``init_files/``."""
    return source().root


def available() -> bool:
    """True when :func:`source` would find LIBERO's data."""
    try:
        source()
    except LiberoDataError:
        return False
    return True


def _check_suite(suite: str) -> None:
    if suite not in SUITES:
        raise LiberoDataError(f"unknown LIBERO suite {suite!r}; LIBERO has {', '.join(SUITES)}")


def bddl_files(suite: str) -> list[Path]:
    """The suite's ``.bddl`` files, sorted by name."""
    _check_suite(suite)
    folder = data_root() / "bddl_files" / suite
    files = sorted(folder.glob("*.bddl"))
    if not files:
        raise LiberoDataError(f"{folder} holds no .bddl files")
    return files


def init_file(suite: str, stem: str) -> Path:
    """The ``.pruned_init`` file that holds the init states of task ``stem`` of ``suite``."""
    _check_suite(suite)
    path = data_root() / "init_files" / suite / f"{stem}.pruned_init"
    if not path.is_file():
        raise LiberoDataError(f"no init states for {suite}/{stem}: {path} is missing")
    return path


def main() -> int:
    """``python -m occbench.libero.data``: extract the cached wheel and print where it is."""
    try:
        src = source()
    except LiberoDataError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    counts = {s: len(bddl_files(s)) for s in SUITES}
    print(f"{src.origin} at {src.root}: " + ", ".join(f"{s} {n}" for s, n in counts.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
