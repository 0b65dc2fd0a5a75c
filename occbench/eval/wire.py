"""Pickle-free messages between a worker and the policy process it talks to.

A message is JSON-able data (dicts, lists, text, numbers, booleans, None) in which
numpy arrays may stand anywhere. It travels as one byte string: a 4-byte big-endian
header length, a JSON header, then each array's raw bytes in order. The reader
rebuilds arrays only of plain numeric dtypes (bool, int, uint, float, complex), so a
message can carry no code: whatever the policy process sends, decoding it runs none.
Numpy scalars become Python numbers, tuples become lists.
"""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np

from occbench.eval.errors import WireError

ARRAY_KEY = "__ndarray__"
NUMERIC_KINDS = frozenset("biufc")
_LEN = struct.Struct(">I")


def encode(obj: Any) -> bytes:
    """``obj`` as one message."""
    buffers: list[memoryview] = []

    def pack(value: Any) -> Any:
        if isinstance(value, np.ndarray):
            if value.dtype.kind not in NUMERIC_KINDS:
                raise WireError(f"an array of dtype {value.dtype} cannot be sent (numbers only)")
            value = np.ascontiguousarray(value)
            buffers.append(memoryview(value).cast("B"))
            return {ARRAY_KEY: [value.dtype.str, list(value.shape), value.nbytes]}
        if isinstance(value, np.generic):
            return value.item()
        if isinstance(value, dict):
            return {str(k): pack(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [pack(v) for v in value]
        if value is None or isinstance(value, (str, bool, int, float)):
            return value
        raise WireError(f"a {type(value).__name__} cannot be sent (arrays and JSON data only)")

    header = json.dumps(pack(obj), allow_nan=True).encode()
    return b"".join([_LEN.pack(len(header)), header, *buffers])


def decode(data: bytes) -> Any:
    """The message in ``data`` (arrays are writable copies)."""
    buf = bytearray(data)
    if len(buf) < _LEN.size:
        raise WireError("a message shorter than its header length")
    (n,) = _LEN.unpack_from(buf)
    try:
        header = json.loads(bytes(buf[_LEN.size : _LEN.size + n]))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise WireError(f"a message whose header is not JSON ({exc})") from None
    offset = _LEN.size + n

    def unpack(value: Any) -> Any:
        nonlocal offset
        if isinstance(value, dict):
            if ARRAY_KEY in value:
                return _array(value[ARRAY_KEY])
            return {k: unpack(v) for k, v in value.items()}
        if isinstance(value, list):
            return [unpack(v) for v in value]
        return value

    def _array(spec: Any) -> np.ndarray:
        nonlocal offset
        try:
            dtype_str, shape, nbytes = spec
            dtype = np.dtype(str(dtype_str))
            shape = tuple(int(s) for s in shape)
        except (TypeError, ValueError) as exc:
            raise WireError(f"a message with a malformed array ({exc})") from None
        if dtype.kind not in NUMERIC_KINDS:
            raise WireError(f"a message with an array of dtype {dtype} (numbers only)")
        if nbytes != dtype.itemsize * int(np.prod(shape)) or offset + nbytes > len(buf):
            raise WireError("a message whose array sizes do not add up")
        out = np.frombuffer(buf, dtype=dtype, count=int(np.prod(shape)), offset=offset)
        offset += nbytes
        return out.reshape(shape)

    return unpack(header)
