#!/usr/bin/env python3
"""Watches a capstack-server while the demo client runs (docker/check.sh): an observer session that
asserts the demo actually drives the robot through the public API.

    python3 docker/check_demo.py --url ws://127.0.0.1:PORT/ws --seconds 20

Passes when, within the time: another session holds the operator role; the joints move (some
joint's range over the run > 0.1 rad); some task target moves (> 5 cm) — the retargeted
skeleton; an external object appears (the detected tag) and moves (> 2 cm); and the solver keeps
solving. Prints what it saw; exits 1 otherwise.
"""
import argparse
import asyncio
import json
import math
import sys
import time

import websockets


def walk_points(targets):
    """(key, [x, y, z]) for every positional target of a state frame."""
    for task, t in targets.items():
        for k in ("position", "point"):
            if isinstance(t.get(k), list):
                yield f"{task}.{k}", t[k]
        for name, p in (t.get("points") or {}).items():
            if isinstance(p, list):
                yield f"{task}.{name}", p


def spread(points):
    lo = [min(p[i] for p in points) for i in range(3)]
    hi = [max(p[i] for p in points) for i in range(3)]
    return math.dist(lo, hi)


async def watch(url, seconds, want_objects):
    q_lo, q_hi = None, None
    targets, objects = {}, {}
    operators, statuses, frames = set(), {}, 0
    session = None
    async with websockets.connect(url, max_size=None) as ws:
        hello = json.loads(await ws.recv())
        session = hello["session"]
        end = time.time() + seconds
        while time.time() < end:
            try:
                raw = await asyncio.wait_for(ws.recv(), max(0.1, end - time.time()))
            except asyncio.TimeoutError:
                break
            if isinstance(raw, bytes):
                continue
            m = json.loads(raw)
            if m.get("type") != "state":
                continue
            frames += 1
            q = m["q"]
            q_lo = list(q) if q_lo is None else [min(a, b) for a, b in zip(q_lo, q)]
            q_hi = list(q) if q_hi is None else [max(a, b) for a, b in zip(q_hi, q)]
            if m.get("operator") is not None:
                operators.add(m["operator"])
            statuses[m["status"]] = statuses.get(m["status"], 0) + 1
            for key, p in walk_points(m.get("targets") or {}):
                targets.setdefault(key, []).append(p)
            for o in m.get("objects") or []:
                objects.setdefault(o["name"], []).append(o["position"])
    joint_range = max((b - a for a, b in zip(q_lo or [], q_hi or [])), default=0.0)
    target_moves = {k: spread(v) for k, v in targets.items()}
    object_moves = {k: spread(v) for k, v in objects.items()}
    report = {"frames": frames, "operators": sorted(operators), "observer_session": session,
              "max_joint_range_rad": round(joint_range, 3),
              "target_moves_m": {k: round(v, 3) for k, v in target_moves.items()},
              "object_moves_m": {k: round(v, 3) for k, v in object_moves.items()}, "statuses": statuses}
    print("demo check:", json.dumps(report))
    failures = []
    if frames < 10:
        failures.append("too few state frames")
    if not operators - {session}:
        failures.append("nobody (the demo client) held the operator role")
    if joint_range <= 0.1:
        failures.append(f"the joints hardly moved ({joint_range:.3f} rad)")
    if not any(v > 0.05 for v in target_moves.values()):
        failures.append("no task target moved by more than 5 cm")
    if want_objects and not any(v > 0.02 for v in object_moves.values()):
        failures.append("no detected object appeared and moved")
    if sum(n for s, n in statuses.items() if s in ("solved", "max_iterations")) < 0.9 * frames:
        failures.append(f"solver statuses {statuses}")
    return failures


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", required=True)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--no-objects", action="store_true", help="do not require a detected object (no camera support)")
    a = ap.parse_args()
    failures = asyncio.run(watch(a.url, a.seconds, not a.no_objects))
    for f in failures:
        print("demo check FAILED:", f, file=sys.stderr)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
