#!/usr/bin/env python3
"""A small policy server speaking openpi's websocket protocol, for `playtable eval --policy
ws://HOST:PORT`. It uses what openpi's users have installed: `openpi-client`'s
`msgpack_numpy` and `websockets`.

    pip install openpi-client websockets
    python examples/policy_server.py --port 8000 &
    playtable eval --policy ws://127.0.0.1:8000 --chains 5 --out /tmp/remote

The protocol, as openpi's WebsocketPolicyServer speaks it: on connect the server sends its
metadata (a msgpack map); then each message from the client is an observation (a map of numpy
arrays and the `prompt` string) and each reply a map with `actions`, here a chunk [K, 7] of
CALVIN's relative actions. An exception is sent back as text, and the connection closed, as
openpi's server does.

The policy is trivial on purpose (the loop is the point, not the score): it moves the hand
toward a point above the desk, opening and closing the gripper in turn, from `robot_obs`
alone. Replace `HoverPolicy` with your model's `infer(obs) -> {"actions": ...}`.

--log FILE writes one JSON line per request (the keys, dtypes and shapes received, the prompt,
the actions sent), which the tests compare with what playtable executed.
"""

import argparse
import asyncio
import json
import time
import traceback

import numpy as np
import websockets.asyncio.server
from openpi_client import msgpack_numpy


class HoverPolicy:
    """Relative actions toward `target` (m), as a chunk of `chunk` steps."""

    def __init__(self, chunk=4, target=(0.0, -0.1, 0.6)):
        self.chunk = chunk
        self.target = np.asarray(target, dtype=np.float64)
        self.calls = 0

    def infer(self, obs):
        tcp = np.asarray(obs["robot_obs"], dtype=np.float64)[:3]
        # CALVIN's relative actions are normalized: 1 = 2 cm per step.
        step = np.clip((self.target - tcp) / 0.02, -1.0, 1.0)
        gripper = 1.0 if (self.calls // 10) % 2 == 0 else -1.0
        self.calls += 1
        actions = np.zeros((self.chunk, 7), dtype=np.float32)
        actions[:, :3] = step * 0.5
        actions[:, 6] = gripper
        return {"actions": actions}


def describe(obs):
    out = {}
    for k, v in obs.items():
        if isinstance(v, np.ndarray):
            out[k] = {"dtype": v.dtype.str, "shape": list(v.shape)}
        else:
            out[k] = {"type": type(v).__name__}
    return out


async def serve(host, port, chunk, log_path, fail_after, delay_ms):
    log = open(log_path, "a", encoding="utf-8") if log_path else None
    packer = msgpack_numpy.Packer()
    requests = 0

    async def handler(ws):
        nonlocal requests
        policy = HoverPolicy(chunk=chunk)
        await ws.send(packer.pack({"server": "playtable example", "chunk": chunk}))
        while True:
            try:
                obs = msgpack_numpy.unpackb(await ws.recv())
                requests += 1
                if fail_after and requests > fail_after:
                    raise RuntimeError(f"failing on purpose after {fail_after} requests")
                started = time.monotonic()
                reply = policy.infer(obs)
                if delay_ms:
                    # A slower model, for measuring how --jobs hides a server's latency.
                    await asyncio.sleep(delay_ms / 1000)
                reply["server_timing"] = {"infer_ms": (time.monotonic() - started) * 1000}
                await ws.send(packer.pack(reply))
                if log:
                    line = {
                        "obs": describe(obs),
                        "prompt": obs.get("prompt"),
                        "robot_obs": np.asarray(obs["robot_obs"]).tolist(),
                        "actions": reply["actions"].tolist(),
                    }
                    log.write(json.dumps(line) + "\n")
                    log.flush()
            except websockets.ConnectionClosed:
                break
            except Exception:
                await ws.send(traceback.format_exc())
                await ws.close(code=1011, reason="internal server error: traceback in the previous frame")
                break

    async with websockets.asyncio.server.serve(handler, host, port, compression=None, max_size=None) as server:
        # Tells a test (or a script) which port was bound when --port 0 asked for any.
        bound = server.sockets[0].getsockname()[1]
        print(f"serving on ws://{host}:{bound}", flush=True)
        await server.serve_forever()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000, help="0 picks a free port (printed)")
    p.add_argument("--chunk", type=int, default=4, help="actions per reply")
    p.add_argument("--log", help="append one JSON line per request to this file")
    p.add_argument("--fail-after", type=int, default=0, help="raise after this many requests (for tests)")
    p.add_argument("--delay-ms", type=float, default=0, help="wait this long per request (a slower model)")
    a = p.parse_args()
    try:
        asyncio.run(serve(a.host, a.port, a.chunk, a.log, a.fail_after, a.delay_ms))
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
