"""A policy server written to openpi's documented websocket protocol, for the client's tests.

    python openpi_server.py --port P [--metadata JSON] [--log FILE] [--exit-on-call N]
                            [--handshake text]

On connect it sends its metadata (msgpack); each binary frame it then receives is an
observation (msgpack with numpy arrays, openpi's encoding), answered with
``{"actions": chunk}``, a known (horizon, 7) chunk for call k (counted over the process,
from 1): row j is ``[k / 1000, j / 100, 0, 0, 0, 0, -1]``. Every call is logged as a
JSON line (call, keys, image shapes and dtypes, state, prompt). ``--exit-on-call N``
dies on receiving call N (a server lost mid-run); ``--handshake text`` greets with a
text frame instead of metadata (a server that is not openpi's). Prints ``ready`` once
listening.
"""

import argparse
import asyncio
import json
import os

import msgpack
import numpy as np
import websockets.asyncio.server
import websockets.exceptions


def pack(obj):
    if isinstance(obj, np.ndarray):
        return {b"__ndarray__": True, b"data": obj.tobytes(), b"dtype": obj.dtype.str,
                b"shape": obj.shape}  # fmt: skip
    raise TypeError(type(obj))


def unpack(obj):
    if b"__ndarray__" in obj:
        return np.ndarray(buffer=obj[b"data"], dtype=np.dtype(obj[b"dtype"]), shape=obj[b"shape"])
    return obj


def chunk(call, horizon):
    rows = np.zeros((horizon, 7))
    rows[:, 0] = call / 1000
    rows[:, 1] = np.arange(horizon) / 100
    rows[:, 6] = -1.0
    return rows


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--metadata", default="{}")
    p.add_argument("--horizon", type=int, default=10)
    p.add_argument("--log", default=None)
    p.add_argument("--exit-on-call", type=int, default=0)
    p.add_argument("--handshake", choices=("metadata", "text"), default="metadata")
    args = p.parse_args()
    metadata = json.loads(args.metadata)
    calls = 0

    async def handler(ws):
        try:
            await answer(ws)
        except websockets.exceptions.ConnectionClosed:
            pass  # a client that went away

    async def answer(ws):
        nonlocal calls
        if args.handshake == "text":
            await ws.send("hello, I am not a policy server")
        else:
            await ws.send(msgpack.packb(metadata, default=pack))
        async for frame in ws:
            calls += 1
            if calls == args.exit_on_call:
                os._exit(0)
            obs = msgpack.unpackb(frame, object_hook=unpack)
            if args.log:
                entry = {"call": calls}
                for key, value in obs.items():
                    if isinstance(value, np.ndarray):
                        entry[key] = {"shape": list(value.shape), "dtype": value.dtype.str}
                        if value.ndim == 1:
                            entry[key]["values"] = value.tolist()
                        if value.ndim == 3:
                            entry[key]["mean"] = float(value.mean())
                    else:
                        entry[key] = value
                with open(args.log, "a") as f:
                    f.write(json.dumps(entry) + "\n")
            await ws.send(msgpack.packb({"actions": chunk(calls, args.horizon)}, default=pack))

    async def serve():
        async with websockets.asyncio.server.serve(handler, "127.0.0.1", args.port,
                                                   compression=None, max_size=None):  # fmt: skip
            print("ready", flush=True)
            await asyncio.Future()

    asyncio.run(serve())


if __name__ == "__main__":
    main()
