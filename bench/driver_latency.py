#!/usr/bin/env python3
"""End-to-end latency of the robot backends: an operator's set_targets → the first state frame
whose *measured* q moved (docs/benchmarks.md, "Robot drivers: end-to-end latency").

    CAPSTACK_SERVER=build/release/bin/capstack-server /usr/bin/python3 bench/driver_latency.py [--moves 15]

For each backend the real server runs at 500 Hz with one state frame per tick (--stream-rate 500);
the operator alternates the left wrist's target between two points 10 cm apart, each time once
the robot is at rest, and the latency is the state frame's server stamp minus the time the
set_targets was sent (one machine, one clock). Backends, side by side in one run:
  kinematic          — the controller's own integration (no measurement; the reference)
  mujoco             — the MuJoCo physics (measured q from the simulation)
  driver             — clients/driver.py, no latency or lag: the protocol's own cost
  driver 5 ms + lag  — clients/driver.py with 5 ms latency, 1 ms jitter, 2 ms lag, 1 % drops
"""
import argparse
import asyncio
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "tests", "api"))
sys.path.insert(0, os.path.join(ROOT, "clients"))
from test_server import Client, Server  # noqa: E402
import driver as ref  # noqa: E402

TOKEN = "bench"
A = [0.45, 0.35, 1.15]
B = [0.45, 0.25, 1.15]
MOTION = 1e-5     # rad: a joint moved this far from its rest value
REST = 1e-3       # rad/s: all joints slower than this (measured or commanded q̇)


class Recorder(Client):
    def __init__(self, ws):
        super().__init__(ws)
        self.log = []

    def on_state(self, m):
        super().on_state(m)
        self.log.append(m)


async def measure(server, moves, driver_kw):
    op = await Recorder.connect(server)
    await op.call({"type": "subscribe", "id": "s", "state": True, "events": True, "rate": 500})
    await op.call({"type": "take_operator", "id": "op"})

    async def beat():
        while True:
            await op.send({"type": "heartbeat"})
            await asyncio.sleep(0.05)
    hb = asyncio.ensure_future(beat())
    d = task = None
    if driver_kw is not None:
        joints = [j["name"] for j in server_model(server)["joints"]]
        d = ref.Driver(server.url(), joints, token=TOKEN, **driver_kw)
        await d.connect()
        task = asyncio.ensure_future(d.run())
        for i in range(200):
            r = await op.call({"type": "release_estop", "id": f"r{i}"})
            if r["type"] == "ack":
                break
            await asyncio.sleep(0.02)
    latencies = []
    for k in range(moves + 1):
        # At rest first.
        end = time.time() + 3.0
        while time.time() < end:
            await asyncio.sleep(0.05)
            s = op.log[-1]
            v = s["robot"]["qdot_measured"] if s["robot"]["measured"] and driver_kw is None else s["qdot"]
            if max(abs(x) for x in v) < REST and max(abs(x) for x in s["qdot"]) < REST:
                break
        await asyncio.sleep(0.05 + 0.013 * (k % 7))  # a different phase of the control period each time
        rest = op.log[-1]["q"]
        n0 = len(op.log)
        t0 = time.time()
        await op.send({"type": "set_targets", "id": f"t{k}", "targets": {"left_wrist": {"position": A if k % 2 else B}}})
        moved = None
        end = time.time() + 2.0
        while moved is None and time.time() < end:
            await asyncio.sleep(0.005)
            for s in op.log[n0:]:
                if s["stamp"] >= t0 and max(abs(a - b) for a, b in zip(s["q"], rest)) > MOTION:
                    moved = s
                    break
        if moved is None:
            raise RuntimeError("the robot did not move")
        if k > 0:  # the first move also starts from the startup pose: left out
            latencies.append(moved["stamp"] - t0)
    hb.cancel()
    if d is not None:
        await d.close()
        await asyncio.wait_for(task, 5)
    await op.close()
    return latencies


def server_model(server):
    import json
    _, _, raw = server.get("/api/model")
    return json.loads(raw)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--moves", type=int, default=15)
    a = p.parse_args()
    cases = [("kinematic", ("--backend", "kinematic"), None),
             ("mujoco", ("--backend", "mujoco"), None),
             ("driver", ("--backend", "driver", "--driver-token", TOKEN), {"lag": 0.0}),
             ("driver 5 ms + lag", ("--backend", "driver", "--driver-token", TOKEN),
              {"latency": 0.005, "jitter": 0.001, "lag": 0.002, "drop": 0.01})]
    print(f"{'backend':<20} {'moves':>5} {'median ms':>10} {'p90 ms':>8} {'max ms':>8}")
    for name, args, driver_kw in cases:
        server = Server("--stream-rate", "500", "--lease-timeout", "1.0", *args)
        try:
            lat = sorted(asyncio.run(measure(server, a.moves, driver_kw)))
        finally:
            server.stop()
        p90 = lat[int(0.9 * (len(lat) - 1))]
        print(f"{name:<20} {len(lat):>5} {statistics.median(lat) * 1e3:>10.2f} {p90 * 1e3:>8.2f} {lat[-1] * 1e3:>8.2f}", flush=True)


if __name__ == "__main__":
    main()
