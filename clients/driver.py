#!/usr/bin/env python3
"""A reference robot driver for capstack's `driver` backend (docs/driver.md): it speaks the
WebSocket subprotocol capstack.driver.v1 and emulates a servo with configurable latency,
jitter, first-order lag, measurement noise and dropped packets.

    python3 clients/driver.py --url ws://127.0.0.1:8080/ws --token T [--rate 500] [--latency 0.005]
        [--jitter 0.001] [--lag 0.005] [--noise 0] [--drop 0.01] [--seconds S]

The emulated servo, per step of 1/rate:
  - a command received at time t takes effect at t + latency + U(0, jitter) (the newest due one
    wins; a command is lost with probability `drop`);
  - q follows the commanded q with a first-order lag: q += (q_c - q) (1 - exp(-dt / lag))
    (lag 0: q = q_c at once);
  - it measures q + N(0, noise²) and q̇ (the lag's velocity), and sends the measurement unless it is
    dropped (probability `drop`); effort is the servo's k (q_c - q) when --effort is given.
Before the first command arrives the servo is at --initial (a JSON list in the driver's joint order,
or the server's home configuration from /api/model by default).

The joint names and order come from the server's /api/model unless --joints lists them (the
server maps them onto its model by name). Standard library + python3-websockets (Debian).
Also used as a module by tests/api/test_driver.py and bench/driver_latency.py.
"""
import argparse
import asyncio
import http.client
import json
import math
import random
import struct
import sys
import time
import urllib.parse

import websockets

SUBPROTOCOL = "capstack.driver.v1"
MAGIC = 0x52445343  # b"CSDR" little-endian
VERSION = 1
HELLO, WELCOME, REFUSE, COMMAND, MEASUREMENT, REJECT = 1, 2, 3, 4, 5, 6
HAS_VELOCITY, HAS_EFFORT = 1, 2
STATUS_FAULT, STATUS_ESTOP = 1, 2
HEADER = struct.Struct("<IHHII")  # magic, version, type, length, reserved


def frame(kind, payload):
    return HEADER.pack(MAGIC, VERSION, kind, HEADER.size + len(payload), 0) + payload


def encode_hello(token, rate, joints):
    t = token.encode()
    body = struct.pack("<I", len(t)) + t + struct.pack("<dI", rate, len(joints))
    for j in joints:
        n = j.encode()
        body += struct.pack("<H", len(n)) + n
    return frame(HELLO, body)


def encode_measurement(seq, stamp, command_seq, status, q, qdot=None, effort=None):
    fields = (HAS_VELOCITY if qdot is not None else 0) | (HAS_EFFORT if effort is not None else 0)
    body = struct.pack("<QdQII", seq, stamp, command_seq, status, fields)
    for a in (q, qdot, effort):
        if a is not None:
            body += struct.pack(f"<{len(a)}d", *a)
    return frame(MEASUREMENT, body)


def decode(data):
    """(type, fields dict) of a server frame; raises ValueError on a malformed one."""
    if len(data) < HEADER.size:
        raise ValueError("short frame")
    magic, version, kind, length, _ = HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION or length != len(data):
        raise ValueError("bad header")
    body = data[HEADER.size:]
    if kind == WELCOME:
        rate, stale, joints, _ = struct.unpack("<ddII", body)
        return kind, {"rate": rate, "measurement_timeout": stale, "joints": joints}
    if kind in (REFUSE, REJECT):
        (n,) = struct.unpack_from("<H", body)
        reason = body[2:2 + n].decode()
        (m,) = struct.unpack_from("<I", body, 2 + n)
        message = body[6 + n:6 + n + m].decode()
        return kind, {"reason": reason, "message": message}
    if kind == COMMAND:
        seq, stamp = struct.unpack_from("<Qd", body)
        n = (len(body) - 16) // 16
        values = struct.unpack_from(f"<{2 * n}d", body, 16)
        return kind, {"sequence": seq, "stamp": stamp, "q": list(values[:n]), "qdot": list(values[n:])}
    raise ValueError(f"unknown frame type {kind}")


class Refused(Exception):
    def __init__(self, reason, message):
        super().__init__(f"{reason}: {message}")
        self.reason = reason
        self.message = message


def server_model(url):
    """/api/model of the server behind a ws:// URL."""
    u = urllib.parse.urlparse(url)
    c = http.client.HTTPConnection(u.hostname, u.port or 80, timeout=10)
    c.request("GET", "/api/model")
    r = c.getresponse()
    body = r.read()
    c.close()
    if r.status != 200:
        raise RuntimeError(f"/api/model: HTTP {r.status}")
    return json.loads(body)


class Driver:
    """One emulated servo behind one driver connection."""

    def __init__(self, url, joints, token="", rate=500.0, latency=0.0, jitter=0.0, lag=0.0, noise=0.0, drop=0.0,
                 initial=None, effort=False, stiffness=100.0, seed=1):
        self.url, self.joints, self.token, self.rate = url, list(joints), token, rate
        self.latency, self.jitter, self.lag, self.noise, self.drop = latency, jitter, lag, noise, drop
        self.effort, self.stiffness = effort, stiffness
        self.rng = random.Random(seed)
        # No initial configuration: the servo starts where the first command puts it (and measures
        # nothing before that).
        self.start_at_command = initial is None
        self.q = list(initial) if initial is not None else [0.0] * len(self.joints)
        self.qdot = [0.0] * len(self.joints)
        self.target = None  # (seq, q) of the command in effect
        self.pending = []   # (due, seq, q) received, not yet in effect
        self.ws = None
        self.welcome = None
        self.rejects = []   # Reject frames from the server
        self.silent = False  # True: no measurements (a driver that hangs)
        self.sent = 0
        self.commands = 0
        self.last_sent = 0.0  # time.time() of the last measurement sent
        self.status = 0
        self.override = None  # a function (seq, q, qdot) -> bytes replacing the next measurement

    async def connect(self):
        self.ws = await websockets.connect(self.url, subprotocols=[SUBPROTOCOL], max_size=None, compression=None)
        await self.ws.send(encode_hello(self.token, self.rate, self.joints))
        kind, fields = decode(await asyncio.wait_for(self.ws.recv(), 10))
        if kind == REFUSE:
            await self.ws.close()
            raise Refused(fields["reason"], fields["message"])
        if kind != WELCOME:
            raise RuntimeError(f"expected welcome, got frame type {kind}")
        self.welcome = fields
        return fields

    async def _receive(self):
        try:
            async for data in self.ws:
                kind, fields = decode(data)
                if kind == COMMAND:
                    self.commands += 1
                    if self.drop and self.rng.random() < self.drop:
                        continue
                    due = time.monotonic() + self.latency + (self.rng.uniform(0.0, self.jitter) if self.jitter else 0.0)
                    self.pending.append((due, fields["sequence"], fields["q"]))
                elif kind == REJECT:
                    self.rejects.append(fields)
        except websockets.ConnectionClosed:
            pass

    def _step(self, now, dt):
        due = [p for p in self.pending if p[0] <= now]
        if due:
            self.pending = [p for p in self.pending if p[0] > now]
            newest = max(due, key=lambda p: p[1])
            if self.target is None or newest[1] > self.target[0]:
                if self.target is None and self.start_at_command:
                    self.q = list(newest[2])
                self.target = (newest[1], newest[2])
        if self.target is None:
            self.qdot = [0.0] * len(self.q)
            return
        a = 1.0 if self.lag <= 0 else 1.0 - math.exp(-dt / self.lag)
        new = [q + (c - q) * a for q, c in zip(self.q, self.target[1])]
        self.qdot = [(n - q) / dt for n, q in zip(new, self.q)] if dt > 0 else [0.0] * len(new)
        self.q = new

    async def run(self, seconds=None):
        """The servo loop at `rate` until `seconds` pass or the server closes the connection."""
        receiver = asyncio.ensure_future(self._receive())
        period = 1.0 / self.rate
        start = last = time.monotonic()
        deadline = start
        seq = 0
        try:
            while not receiver.done() and (seconds is None or time.monotonic() - start < seconds):
                deadline += period
                await asyncio.sleep(max(0.0, deadline - time.monotonic()))
                now = time.monotonic()
                if now - deadline > 0.05:
                    deadline = now  # far behind (a stopped process): no burst of catch-up steps
                self._step(now, now - last)
                last = now
                if self.silent or (self.target is None and self.start_at_command):
                    continue
                if self.drop and self.rng.random() < self.drop:
                    continue
                seq += 1
                q = [v + self.rng.gauss(0.0, self.noise) for v in self.q] if self.noise else self.q
                effort = None
                if self.effort and self.target is not None:
                    effort = [self.stiffness * (c - v) for c, v in zip(self.target[1], self.q)]
                cmd = self.target[0] if self.target else 0
                if self.override is not None:
                    data, self.override = self.override(seq, q, self.qdot), None
                else:
                    data = encode_measurement(seq, time.time(), cmd, self.status, q, self.qdot, effort)
                try:
                    await self.ws.send(data)
                except websockets.ConnectionClosed:
                    break
                self.sent += 1
                self.last_sent = time.time()
        finally:
            receiver.cancel()

    async def close(self):
        if self.ws is not None:
            await self.ws.close()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--url", default="ws://127.0.0.1:8080/ws")
    p.add_argument("--token", default="", help="the driver token (robot.driver.token / --driver-token)")
    p.add_argument("--rate", type=float, default=500.0, help="servo and measurement rate [Hz]")
    p.add_argument("--latency", type=float, default=0.0, help="command to effect [s]")
    p.add_argument("--jitter", type=float, default=0.0, help="extra uniform latency [s]")
    p.add_argument("--lag", type=float, default=0.005, help="first-order lag time constant [s] (0: none)")
    p.add_argument("--noise", type=float, default=0.0, help="measurement noise, standard deviation [rad or m]")
    p.add_argument("--drop", type=float, default=0.0, help="probability that a command or a measurement is lost")
    p.add_argument("--effort", action="store_true", help="send an effort estimate with each measurement")
    p.add_argument("--joints", help="comma-separated joint names in the driver's order (default: the server's)")
    p.add_argument("--initial", help="JSON list: the servo's configuration before the first command (default: the server's home)")
    p.add_argument("--seconds", type=float, help="stop after this long (default: until the server closes)")
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args(argv)
    model = None
    if a.joints:
        joints = a.joints.split(",")
    else:
        model = server_model(a.url)
        joints = [j["name"] for j in model["joints"]]
    if a.initial:
        initial = json.loads(a.initial)
    else:
        model = model or server_model(a.url)
        home = dict(zip([j["name"] for j in model["joints"]], model["home"]))
        initial = [home.get(j, 0.0) for j in joints]

    async def go():
        d = Driver(a.url, joints, a.token, a.rate, a.latency, a.jitter, a.lag, a.noise, a.drop, initial, a.effort, seed=a.seed)
        try:
            w = await d.connect()
        except Refused as e:
            print(f"driver: refused: {e}", file=sys.stderr)
            return 1
        print(f"driver: connected, {w['joints']} joints, server {w['rate']:.0f} Hz, measurement timeout {w['measurement_timeout'] * 1e3:.0f} ms",
              flush=True)
        await d.run(a.seconds)
        await d.close()
        print(f"driver: {d.sent} measurements sent, {d.commands} commands received, {len(d.rejects)} rejected", flush=True)
        return 0

    return asyncio.run(go())


if __name__ == "__main__":
    sys.exit(main())
