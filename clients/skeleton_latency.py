#!/usr/bin/env python3
"""Measure the latency from a skeleton frame's arrival to the first state frame that reflects it.

    python3 clients/skeleton_latency.py --url ws://127.0.0.1:8080/ws [--frames 300] [--rate 30]

Sends MediaPipe frames of a waving operator (each with a unique capture time "stamp") and watches
the state stream for the first frame whose skeleton.stamp is that frame's. Reports, in ms:
  client   send -> first reflecting state frame received by this client (both network hops)
  queue    arrival at the server (skeleton.received) -> applied by the control loop (skeleton.applied)
  publish  arrival -> the end of the tick of that state frame (state.stamp)
The state stream runs at the server's stream rate (60 Hz by default), which dominates. Needs the
operator role (the server must not have another operator). Python 3 + python3-websockets only.
"""
import argparse
import asyncio
import json
import math
import sys
import time

import websockets


def waving_frame(t):
    """33 MediaPipe world landmarks (x = operator's left, y down, z away from the camera)."""
    pts = [[0.0, -0.6, -0.05]] * 33
    pts = [list(p) for p in pts]
    pts[11], pts[12] = [0.19, -0.5, 0.0], [-0.19, -0.5, 0.0]
    pts[23], pts[24] = [0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]
    pts[13], pts[15] = [0.22, -0.22, -0.05], [0.25, 0.0, -0.1]
    a = 0.6 * math.sin(2 * math.pi * 1.5 * t)
    pts[14] = [-0.48, -0.52, 0.0]
    pts[16] = [-0.48 - 0.26 * math.sin(a), -0.52 - 0.26 * math.cos(a), -0.05]
    pts[7], pts[8], pts[0] = [0.07, -0.68, 0.0], [-0.07, -0.68, 0.0], [0.0, -0.66, -0.1]
    return pts


def pct(values, q):
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


async def run(args):
    async with websockets.connect(args.url, max_size=None) as ws:
        hello = json.loads(await ws.recv())
        await ws.send(json.dumps({"type": "take_operator", "id": "op", "token": args.token}))
        sent = {}        # stamp -> client send time
        results = []     # (client, queue, publish) [s]
        done = asyncio.Event()
        errors = []

        async def reader():
            async for raw in ws:
                now = time.time()
                m = json.loads(raw)
                if m.get("type") == "error":
                    errors.append(m)
                    if m.get("id") == "op":
                        done.set()
                        return
                elif m.get("type") == "state" and "skeleton" in m:
                    sk = m["skeleton"]
                    t_send = sent.pop(round(sk["stamp"], 6), None)
                    if t_send is not None:
                        results.append((now - t_send, sk["applied"] - sk["received"], m["stamp"] - sk["received"]))
                        # Older frames never shown (overtaken within one stream period) are dropped.
                        for k in [k for k in sent if k < sk["stamp"]]:
                            sent.pop(k)

        task = asyncio.ensure_future(reader())
        t0 = time.time()
        for i in range(args.frames):
            if done.is_set():
                break
            stamp = round(t0 + i / args.rate, 6)
            msg = {"type": "skeleton_frame", "format": "mediapipe_pose", "stamp": stamp, "points": waving_frame(i / args.rate)}
            sent[stamp] = time.time()
            await ws.send(json.dumps(msg))
            await asyncio.sleep(max(0.0, t0 + (i + 1) / args.rate - time.time()))
        await asyncio.sleep(0.3)
        task.cancel()
        if errors:
            print("errors:", errors[:3], file=sys.stderr)
            return 1
        if not results:
            print("no state frame reflected a skeleton frame", file=sys.stderr)
            return 1
        print(f"server: rate {hello['rate']} Hz, stream {hello['stream_rate']} Hz; {len(results)} of {args.frames} frames seen "
              f"in the state stream (the others were overtaken within one stream period)")
        for name, k in (("client  send -> state received", 0), ("queue   arrival -> applied", 1), ("publish arrival -> state tick", 2)):
            v = [r[k] * 1000 for r in results]
            print(f"  {name:32s} median {pct(v, 0.5):6.2f} ms   95% {pct(v, 0.95):6.2f} ms   max {max(v):6.2f} ms")
        return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--url", default="ws://127.0.0.1:8080/ws")
    ap.add_argument("--token", default="")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--rate", type=float, default=30.0)
    args = ap.parse_args()
    return asyncio.run(run(args))


if __name__ == "__main__":
    sys.exit(main())
