"""msgpack with numpy arrays, as openpi's policy servers send and read them.

An array travels as a map ``{b"__ndarray__": True, b"data": raw bytes, b"dtype": dtype
string, b"shape": shape}``, a numpy scalar as ``{b"__npgeneric__": True, b"data": its
value, b"dtype": ...}`` (openpi's ``openpi_client.msgpack_numpy``). Only numeric and
text dtypes are packed or unpacked: never objects, so nothing received can run code.
"""

from __future__ import annotations

from typing import Any

import numpy as np

REFUSED_KINDS = frozenset("VOc")
"""dtype kinds openpi's codec refuses (void, object, complex); ours refuses them both ways."""


def _msgpack() -> Any:
    try:
        import msgpack
    except ImportError:
        from occbench.policies.registry import PolicyError

        raise PolicyError("talking to a policy server needs msgpack: pip install msgpack") from None
    return msgpack


def _pack(obj: Any) -> Any:
    if isinstance(obj, (np.ndarray, np.generic)) and obj.dtype.kind in REFUSED_KINDS:
        raise ValueError(f"cannot send an array of dtype {obj.dtype}")
    if isinstance(obj, np.ndarray):
        return {
            b"__ndarray__": True,
            b"data": np.ascontiguousarray(obj).tobytes(),
            b"dtype": obj.dtype.str,
            b"shape": list(obj.shape),
        }
    if isinstance(obj, np.generic):
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    raise TypeError(f"cannot send a {type(obj).__name__}")


def _unpack(obj: dict[Any, Any]) -> Any:
    if b"__ndarray__" in obj or b"__npgeneric__" in obj:
        dtype = np.dtype(obj[b"dtype"])
        if dtype.kind in REFUSED_KINDS:
            raise ValueError(f"the server sent an array of dtype {dtype}")
        if b"__ndarray__" in obj:
            shape = tuple(int(s) for s in obj[b"shape"])
            return np.frombuffer(obj[b"data"], dtype=dtype).reshape(shape).copy()
        return dtype.type(obj[b"data"])
    return obj


def packb(obj: Any) -> bytes:
    """``obj`` (dicts, lists, text, numbers, numpy arrays) as msgpack bytes."""
    return _msgpack().packb(obj, default=_pack)


def unpackb(data: bytes) -> Any:
    """msgpack bytes back into Python data with numpy arrays."""
    return _msgpack().unpackb(data, object_hook=_unpack)
