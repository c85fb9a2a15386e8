#!/usr/bin/env python3
"""Replay capstack recordings through the public WebSocket API — the example teleop client.

    python3 clients/replay.py --url ws://127.0.0.1:8080/ws [--token T] [--speed 1.0] [--loop] FILE [FILE ...]

A recording (docs/clients.md) is JSON lines: a header {"recording": "capstack", "version": 1, ...},
then records {"t": s, "msg": {...}} (a protocol message as a client sends it) or
{"t": s, "image": {"camera": name, "file": path}} (sent as a binary image frame). Several files
are merged by t. The client takes the operator role, sends each record at its time (divided by
--speed), keeps the lease alive with heartbeats during pauses, reads every ack/error and exits
non-zero when the server rejected anything (or the connection failed).

Capture times ("stamp" of skeleton frames) are shifted so the first one is the replay's start
and they advance with the replay clock (--keep-stamps sends them unchanged); on --loop every pass
continues the clock, so the server's filters never see time going backwards.

Needs only Python 3 and python3-websockets (Debian).
"""
import argparse
import asyncio
import heapq
import json
import os
import struct
import sys
import time

import websockets


class ReplayError(Exception):
    pass


def load(path):
    """The records of one recording file: a list of (t, kind, payload), in file order."""
    records = []
    base = os.path.dirname(os.path.abspath(path))
    with open(path, encoding="utf-8") as f:
        header = f.readline()
        try:
            h = json.loads(header)
        except ValueError as e:
            raise ReplayError(f"{path}:1: not a JSON header ({e})")
        if not isinstance(h, dict) or h.get("recording") != "capstack" or h.get("version") != 1:
            raise ReplayError(f"{path}:1: not a capstack recording (version 1) header")
        last_t = 0.0
        for n, line in enumerate(f, start=2):
            if not line.strip():
                continue
            try:
                r = json.loads(line)
            except ValueError as e:
                raise ReplayError(f"{path}:{n}: {e}")
            t = r.get("t") if isinstance(r, dict) else None
            if not isinstance(t, (int, float)) or t < 0:
                raise ReplayError(f"{path}:{n}: record without a time 't' >= 0")
            if t < last_t:
                raise ReplayError(f"{path}:{n}: records out of time order")
            last_t = t
            if isinstance(r.get("msg"), dict) and isinstance(r["msg"].get("type"), str):
                records.append((float(t), "msg", r["msg"]))
            elif isinstance(r.get("image"), dict):
                img = r["image"]
                if not isinstance(img.get("camera"), str) or not isinstance(img.get("file"), str):
                    raise ReplayError(f"{path}:{n}: image record needs 'camera' and 'file'")
                records.append((float(t), "image", {"camera": img["camera"], "file": os.path.join(base, img["file"]),
                                                     "stamp": img.get("stamp")}))
            else:
                raise ReplayError(f"{path}:{n}: a record needs 'msg' (a protocol message) or 'image'")
    return records


def merge(recordings):
    """All records of several files, merged by t (stable: file order breaks ties)."""
    keyed = [[(t, i, k, kind, p) for k, (t, kind, p) in enumerate(recs)] for i, recs in enumerate(recordings)]
    return [(t, kind, p) for t, _, _, kind, p in heapq.merge(*keyed)]


def image_frame(camera, data, stamp, id_):
    """The binary image frame of docs/protocol.md: [uint32 LE N][N bytes JSON header][image bytes]."""
    header = {"type": "image", "camera": camera, "id": id_}
    if stamp is not None:
        header["stamp"] = stamp
    h = json.dumps(header).encode()
    return struct.pack("<I", len(h)) + h + data


class Replay:
    def __init__(self, ws, args):
        self.ws = ws
        self.args = args
        self.next_id = 0
        self.pending = {}       # id -> description, waiting for the ack/error
        self.errors = 0
        self.sent = 0
        self.acked = 0
        self.done = asyncio.Event()

    def new_id(self, what):
        self.next_id += 1
        i = f"r{self.next_id}"
        self.pending[i] = what
        return i

    async def reader(self):
        async for raw in self.ws:
            if isinstance(raw, bytes):
                continue
            m = json.loads(raw)
            t = m.get("type")
            if t in ("ack", "error"):
                what = self.pending.pop(m.get("id"), None)
                if t == "ack":
                    self.acked += 1
                else:
                    self.errors += 1
                    if self.errors <= 20:
                        print(f"replay: error for {what or m.get('command')}: {m.get('code')}: {m.get('message')}", file=sys.stderr)
            elif t == "event" and m.get("event") == "watchdog" and not self.args.quiet:
                print(f"replay: watchdog {m.get('state')} ({m.get('reason', '')})", file=sys.stderr)
            elif t == "event" and m.get("event") == "shutdown":
                raise ReplayError("the server shut down")

    async def call(self, msg, what):
        msg = dict(msg)
        msg["id"] = self.new_id(what)
        await self.ws.send(json.dumps(msg))
        self.sent += 1
        return msg["id"]

    async def wait_for(self, id_, timeout=10.0):
        end = time.monotonic() + timeout
        while id_ in self.pending:
            if time.monotonic() > end:
                raise ReplayError(f"no answer to {self.pending[id_]} within {timeout} s")
            await asyncio.sleep(0.005)

    async def run(self, records):
        hello = json.loads(await self.ws.recv())
        if hello.get("type") != "hello":
            raise ReplayError("the server did not say hello")
        lease = float(hello.get("lease_timeout", 0.2))
        reader = asyncio.ensure_future(self.reader())
        try:
            # State frames are not needed: events only (acks and errors always come).
            await self.wait_for(await self.call({"type": "subscribe", "state": False, "events": True}, "subscribe"))
            before = self.errors
            take = {"type": "take_operator"}
            if self.args.token:
                take["token"] = self.args.token
            await self.wait_for(await self.call(take, "take_operator"))
            if self.errors > before:
                raise ReplayError("could not take the operator role")
            await self.play(records, lease)
            # Wait for the last answers.
            end = time.monotonic() + 10.0
            while self.pending and time.monotonic() < end:
                await asyncio.sleep(0.01)
            if self.pending:
                raise ReplayError(f"{len(self.pending)} commands were not answered")
            if self.args.release:
                await self.wait_for(await self.call({"type": "release_operator"}, "release_operator"))
        finally:
            reader.cancel()

    async def play(self, records, lease):
        if not records:
            return
        speed = self.args.speed
        duration = records[-1][0]
        first_stamp = next((p["stamp"] for t, k, p in records if k == "msg" and isinstance(p.get("stamp"), (int, float))), None)
        start_wall = time.time()
        start = time.monotonic()
        offset = 0.0  # recording time of this pass's start (grows with --loop)
        heartbeat_every = lease / 3.0
        last_send = time.monotonic()
        passes = 0
        while True:
            for t, kind, payload in records:
                due = start + (offset + t) / speed
                while True:
                    now = time.monotonic()
                    if now >= due:
                        break
                    if now - last_send >= heartbeat_every:  # keep the lease alive through pauses
                        await self.call({"type": "heartbeat"}, "heartbeat")
                        last_send = now
                    await asyncio.sleep(min(due - now, heartbeat_every / 2))
                if kind == "msg":
                    msg = dict(payload)
                    msg.pop("id", None)
                    if (not self.args.keep_stamps and first_stamp is not None and isinstance(msg.get("stamp"), (int, float))):
                        msg["stamp"] = start_wall + (offset + msg["stamp"] - first_stamp) / speed
                    await self.call(msg, f"{msg['type']} at t={t:.3f}")
                else:
                    try:
                        with open(payload["file"], "rb") as f:
                            data = f.read()
                    except OSError as e:
                        raise ReplayError(f"image {payload['file']}: {e}")
                    stamp = start_wall + (offset + t) / speed
                    await self.ws.send(image_frame(payload["camera"], data, stamp, self.new_id(f"image at t={t:.3f}")))
                    self.sent += 1
                last_send = time.monotonic()
            passes += 1
            if not self.args.loop:
                break
            offset += duration + 1.0 / 30.0
            if not self.args.quiet:
                print(f"replay: pass {passes} done, looping", file=sys.stderr)


async def main_async(args):
    recordings = [load(p) for p in args.files]
    records = merge(recordings)
    if not args.quiet:
        span = records[-1][0] if records else 0.0
        print(f"replay: {len(records)} records, {span:.2f} s of recording, speed {args.speed:g}"
              + (", looping" if args.loop else ""), file=sys.stderr)
    async with websockets.connect(args.url, max_size=None) as ws:
        r = Replay(ws, args)
        t0 = time.monotonic()
        await r.run(records)
        if not args.quiet:
            print(f"replay: sent {r.sent}, acked {r.acked}, errors {r.errors} in {time.monotonic() - t0:.2f} s", file=sys.stderr)
        return 1 if r.errors else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="+", metavar="FILE", help="recordings (JSON lines), merged by time")
    ap.add_argument("--url", default="ws://127.0.0.1:8080/ws")
    ap.add_argument("--token", default="", help="operator token, when the server has one")
    ap.add_argument("--speed", type=float, default=1.0, help="replay speed (2 = twice as fast)")
    ap.add_argument("--loop", action="store_true", help="start over at the end until interrupted")
    ap.add_argument("--keep-stamps", action="store_true", help="send capture times unchanged")
    ap.add_argument("--release", action="store_true", help="release the operator role at the end (the robot holds)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args()
    if not args.speed > 0:
        ap.error("--speed must be > 0")
    try:
        return asyncio.run(main_async(args))
    except KeyboardInterrupt:
        return 130
    except (ReplayError, OSError, websockets.WebSocketException) as e:
        print(f"replay: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
