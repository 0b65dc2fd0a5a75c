"""LIBERO's ``.pruned_init`` files read without running the code a pickle may name.

A ``.pruned_init`` file is what ``torch.save`` writes for a numpy array: a zip
whose ``archive/data.pkl`` pickles the array (protocol 2: numpy's
``_reconstruct``, ``ndarray``, ``dtype``, and ``_codecs.encode`` for the raw
bytes). LIBERO and LeRobot read it with ``torch.load(weights_only=False)``,
which would run any global the pickle names. Here an Unpickler admits exactly
those four globals (``_codecs.encode`` only for latin-1 text) and refuses every
other one with a line naming the file and the global.
"""

from __future__ import annotations

import codecs
import io
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from occbench.libero.errors import InitFileError


def _latin1_encode(text: str, encoding: str = "utf-8") -> bytes:
    """``_codecs.encode`` as protocol-2 pickles use it for bytes: latin-1 only."""
    if encoding != "latin1" or not isinstance(text, str):
        raise pickle.UnpicklingError(f"_codecs.encode with {encoding!r}")
    return codecs.encode(text, "latin1")


def _reconstruct() -> Any:
    try:
        from numpy._core.multiarray import _reconstruct as fn
    except ImportError:  # numpy < 2
        from numpy.core.multiarray import _reconstruct as fn
    return fn


_ALLOWED: dict[tuple[str, str], Any] = {
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("_codecs", "encode"): _latin1_encode,
}
_RECONSTRUCT = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
}


class _ArrayUnpickler(pickle.Unpickler):
    """Unpickles numpy arrays and nothing else."""

    def __init__(self, data: bytes, origin: str) -> None:
        super().__init__(io.BytesIO(data))
        self.origin = origin

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _RECONSTRUCT:
            return _reconstruct()
        if (module, name) in _ALLOWED:
            return _ALLOWED[(module, name)]
        raise InitFileError(
            f"{self.origin}: refused to load global {module}.{name} (only numpy arrays are read)"
        )

    def persistent_load(self, pid: Any) -> Any:
        raise InitFileError(f"{self.origin}: refused a persistent id (torch tensor storage)")


def _pickle_bytes(path: Path) -> bytes:
    try:
        with zipfile.ZipFile(path) as z:
            names = [n for n in z.namelist() if n.endswith("/data.pkl") or n == "data.pkl"]
            if len(names) != 1:
                raise InitFileError(f"{path}: no single data.pkl in the archive ({len(names)})")
            return z.read(names[0])
    except zipfile.BadZipFile:
        return path.read_bytes()  # a plain pickle (torch's legacy format is not supported)
    except OSError as e:
        raise InitFileError(f"{path}: {e.strerror or e}") from e


def load_init_states(path: str | Path) -> np.ndarray:
    """The init states in a ``.pruned_init`` file: a float64 array of shape (n, d).

    Each row is a flattened MuJoCo state in LIBERO's layout ([time, qpos, qvel]).
    """
    path = Path(path)
    origin = str(path)
    try:
        value = _ArrayUnpickler(_pickle_bytes(path), origin).load()
    except InitFileError:
        raise
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, IndexError) as e:
        raise InitFileError(f"{origin}: not a pickled numpy array ({e})") from e
    if not isinstance(value, np.ndarray) or value.ndim != 2 or value.dtype.kind != "f":
        shape = getattr(value, "shape", None)
        raise InitFileError(f"{origin}: holds {type(value).__name__} {shape}, not an (n, d) array")
    return np.ascontiguousarray(value, dtype=np.float64)
