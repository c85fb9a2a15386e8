#!/usr/bin/env python3
"""API tests for the `driver` robot backend (docs/driver.md) with the reference driver
clients/driver.py: the handshake, steady streaming through an emulated servo, a silent driver,
bad frames, and recovery after a reconnect.

    CAPSTACK_SERVER=build/release/bin/capstack-server /usr/bin/python3 tests/api/test_driver.py [ClassName]
"""
import asyncio
import json
import math
import os
import struct
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import ROOT, Client, ServerTest  # noqa: E402
from test_motion_quality import Analysis, Urdf, scenario_urdf  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "clients"))
import driver as ref  # noqa: E402

TOKEN = "driver-secret"
TIMEOUT = 0.05         # s: the default measurement timeout
TICK = 0.002           # s: 500 Hz
MARGIN_TOLERANCE = 1e-3
STREAM_RATE = 500


class Recorder(Client):
    def __init__(self, ws):
        super().__init__(ws)
        self.log = []

    def on_state(self, m):
        super().on_state(m)
        self.log.append(m)


class DriverCase(ServerTest):
    args = ("--backend", "driver", "--driver-token", TOKEN, "--stream-rate", str(STREAM_RATE), "--lease-timeout", "1.0")

    def model(self):
        status, _, raw = self.server.get("/api/model")
        self.assertEqual(status, 200)
        return json.loads(raw)

    def joints(self):
        return [j["name"] for j in self.model()["joints"]]

    def driver(self, **kw):
        kw.setdefault("token", TOKEN)
        joints = kw.pop("joints", None) or self.joints()
        return ref.Driver(self.server.url(), joints, **kw)

    async def heartbeats(self, c):
        while True:
            await c.send({"type": "heartbeat"})
            await asyncio.sleep(0.05)

    async def cleared(self, op, cause):
        return await op.next(lambda m: m.get("event") == "robot_fault_cleared" and m.get("cause") == cause)

    async def fault(self, op, cause, timeout=2.0):
        return await op.next(lambda m: m.get("event") == "robot_fault" and m.get("cause") == cause, timeout)

    async def release(self, op, what="the driver's measurements flow"):
        """release_estop until it is acknowledged (the fault needs a good measurement first)."""
        for i in range(100):
            r = await op.call({"type": "release_estop", "id": f"rel{i}"})
            if r["type"] == "ack":
                return r
            self.assertEqual(r["code"], "robot_fault", r)
            await asyncio.sleep(0.02)
        self.fail(f"release_estop never acknowledged although {what}")

    async def started(self, d):
        """Connect `d`, run it in the background; returns its task."""
        await d.connect()
        return asyncio.ensure_future(d.run())

    async def stop(self, d, task):
        await d.close()
        await asyncio.wait_for(task, 5)


class DriverHandshakeTest(DriverCase):
    def test_handshake(self):
        async def body():
            op = await Client.connect(self.server)
            self.assertIn("driver", op.hello["model"]["backend"])
            joints = self.joints()
            # Before any driver: held with a fault that says so, and release_estop refuses.
            s = await op.fresh_state()
            self.assertTrue(s["held"])
            self.assertEqual(s["robot"]["fault"], "driver_not_connected")
            await op.call({"type": "take_operator", "id": "op"})
            r = await op.call({"type": "release_estop", "id": "early"})
            self.assertEqual(r["code"], "robot_fault", r)

            async def refused(**kw):
                with self.assertRaises(ref.Refused) as ctx:
                    await self.driver(**kw).connect()
                e = await op.event("driver_refused")
                self.assertEqual(e["reason"], ctx.exception.reason)
                return ctx.exception

            e = await refused(token="wrong")
            self.assertEqual(e.reason, "bad_token")
            e = await refused(joints=joints[:-1])
            self.assertEqual(e.reason, "missing_joints")
            self.assertIn(joints[-1], e.message)
            e = await refused(joints=joints + ["elbow_pitch_joint"])
            self.assertEqual(e.reason, "unknown_joints")
            self.assertIn("elbow_pitch_joint", e.message)
            e = await refused(rate=5.0)
            self.assertEqual(e.reason, "bad_rate")

            # Good: the joints in reverse order, each at its own offset from home, lag so long
            # that the servo stays put: the measured q must be the driver's, mapped by name.
            model = self.model()
            home = dict(zip(joints, model["home"]))
            limits = {j["name"]: (j["lower"], j["upper"]) for j in model["joints"]}
            order = list(reversed(joints))
            initial = []
            for k, name in enumerate(order):
                lo, hi = limits[name]
                v = home[name] + 0.002 * (k + 1)
                initial.append(v if hi is None or v <= hi else home[name] - 0.002 * (k + 1))
            d = self.driver(joints=order, initial=initial, lag=1e3)
            w = await d.connect()
            self.assertEqual(w, {"rate": 500.0, "measurement_timeout": TIMEOUT, "joints": len(joints)})
            task = asyncio.ensure_future(d.run())
            e = await op.event("driver_connected")
            self.assertEqual(e["joints"], len(joints))
            await asyncio.sleep(0.2)
            s = await op.fresh_state()
            self.assertTrue(s["robot"]["measured"])
            by_name = dict(zip(joints, s["q"]))
            for name, v in zip(order, d.q):
                self.assertAlmostEqual(by_name[name], v, delta=1e-6, msg=name)
            self.assertGreater(d.commands, 50, "the server streams commands to the driver")

            # A second driver is refused while the first drives.
            e = await refused()
            self.assertEqual(e.reason, "driver_connected")
            self.assertIn("one driver at a time", e.message)
            await self.release(op)
            await self.stop(d, task)
            e = await op.event("driver_disconnected")
            self.assertEqual(e["reason"], "closed_by_driver")
            await op.close()
        self.run_async(body())


class DriverStreamingTest(DriverCase):
    """500 Hz, 5 ms latency, 1 ms jitter, 2 ms lag, 1 % of commands and measurements dropped: the
    left wrist is driven through a sphere; the robot follows and keeps its margins (distances from
    the streamed capsules, as test_motion_quality.py computes them). The measurement timeout is
    0.2 s here: the Python driver on a loaded 2-core machine stalls for more than 50 ms now and
    then (DriverSilence checks the 50 ms deadline itself)."""
    args = DriverCase.args + ("--measurement-timeout", "0.2")

    def test_steady_streaming(self):
        sphere = {"name": "obstacle", "position": [0.76, 0.36, 1.05], "velocity": [0, 0, 0],
                  "shape": {"type": "sphere", "radius": 0.08}}
        targets = {"left_wrist": {"position": [0.96, 0.36, 1.05], "velocity": [1.0, 0.0, 0.0]}}
        seconds = 5.0
        result = {}

        async def body():
            op = await Recorder.connect(self.server)
            await op.call({"type": "subscribe", "id": "sub", "state": True, "events": True, "rate": STREAM_RATE})
            await op.call({"type": "take_operator", "id": "op"})
            beat = asyncio.ensure_future(self.heartbeats(op))
            d = self.driver(latency=0.005, jitter=0.001, lag=0.002, drop=0.01, noise=1e-5, effort=True, seed=3)
            task = await self.started(d)
            await self.release(op)
            a = await op.call({"type": "set_object", "id": "obj", **sphere})
            self.assertEqual(a["type"], "ack", a)
            n0 = len(op.log)
            a = await op.call({"type": "set_targets", "id": "t", "targets": targets})
            self.assertEqual(a["type"], "ack", a)
            t0 = time.time()
            await asyncio.sleep(seconds)
            rate = d.sent / (time.time() - t0 + 1e-9)
            frames = op.log[n0:]
            beat.cancel()
            faults = [m for m in op.backlog if m.get("event") == "robot_fault"]
            await self.stop(d, task)
            await op.close()
            result.update(frames=frames, slot=a.get("slot"), faults=faults, sent=d.sent, rate=rate, commands=d.commands)
        self.run_async(body())
        frames = result["frames"]
        self.assertEqual(result["faults"], [], "no robot fault while streaming")
        self.assertGreater(len(frames), 0.5 * STREAM_RATE * seconds)
        model = self.model()
        obj = {"shape": {"type": "sphere", "radius": 0.08}, "position": [0.76, 0.36, 1.05], "orientation": [0, 0, 0, 1]}
        slot = [o["slot"] for o in frames[-1]["objects"] if o["name"] == "obstacle"][0]
        an = Analysis(model, {slot: obj}, Urdf(scenario_urdf()))
        worst, tracking, held = math.inf, [], 0
        bad = [(s["time"], s["robot"]["fault"], s["robot"]["tracking_error"]) for s in frames if s["robot"]["fault"]]
        self.assertEqual(bad[:3], [], "robot faults while streaming (time, cause, tracking error)")
        for s in frames:
            m = min(an.margins(s["capsules"]), default=(math.inf, None))
            worst = min(worst, m[0])
            if s["robot"]["tracking_error"] is not None:
                tracking.append(s["robot"]["tracking_error"])
            held += 1 if s["held"] else 0
        tracking.sort()
        p99 = tracking[int(0.99 * (len(tracking) - 1))]
        q_first, q_last = frames[0]["q"], frames[-1]["q"]
        moved = max(abs(a - b) for a, b in zip(q_first, q_last))
        print(f"\ndriver streaming: {result['sent']} measurements in {seconds:g} s ({result['rate']:.0f} Hz sent), "
              f"{result['commands']} commands received; {len(frames)} frames, min d - d_s {worst * 1e3:+.2f} mm, "
              f"tracking error p99 {p99:.2e} rad (max {tracking[-1]:.2e}), joints moved up to {moved:.3f} rad, held {held}",
              flush=True)
        self.assertGreater(result["rate"], 350, "the reference driver keeps close to 500 Hz")
        self.assertGreaterEqual(worst, -MARGIN_TOLERANCE, "margin by our own distances")
        self.assertLess(worst, 0.02, "the wrist reached the obstacle: the robot follows")
        self.assertGreater(moved, 0.1)
        self.assertLess(p99, 0.02)
        self.assertEqual(held, 0)


class DriverSilenceTest(DriverCase):
    """A silent driver holds the robot within the measurement timeout; its measurements coming
    back plus release_estop recover; a disconnect holds, a reconnect plus release_estop recovers."""

    def test_silence_disconnect_reconnect(self):
        async def body():
            op = await Recorder.connect(self.server)
            await op.call({"type": "take_operator", "id": "op"})
            beat = asyncio.ensure_future(self.heartbeats(op))
            d = self.driver(lag=0.002)
            task = await self.started(d)
            await self.release(op)
            await asyncio.sleep(0.3)
            self.assertIsNone(op.state["robot"]["fault"])
            n0 = len(op.log)
            d.silent = True
            await asyncio.sleep(0.01)
            last = d.last_sent
            e = await self.fault(op, "measurement_stale")
            self.assertGreater(e["value"], TIMEOUT)
            await asyncio.sleep(0.05)
            first = next(s for s in op.log[n0:] if s["robot"]["fault"] == "measurement_stale")
            delay = first["stamp"] - last
            print(f"\ndriver silence: held {delay * 1e3:.1f} ms after the last measurement was sent "
                  f"(timeout {TIMEOUT * 1e3:g} ms), event value {e['value'] * 1e3:.1f} ms", flush=True)
            self.assertGreaterEqual(delay, TIMEOUT - 0.002)
            self.assertLessEqual(delay, TIMEOUT + 2 * TICK + 0.02, "held within the documented deadline")
            self.assertTrue(first["held"])
            self.assertTrue(all(v == 0 for v in first["qdot"]))
            # Still silent: release_estop is refused.
            r = await op.call({"type": "release_estop", "id": "silent"})
            self.assertEqual(r["code"], "robot_fault")
            d.silent = False
            await self.release(op)
            await self.cleared(op, "measurement_stale")
            # Disconnect: hold, event naming the cause.
            await self.stop(d, task)
            e = await self.fault(op, "driver_disconnected")
            self.assertTrue((await op.fresh_state())["held"])
            # Reconnect: the fault stays until release_estop, which succeeds once measurements flow.
            d2 = self.driver(lag=0.002)
            task2 = await self.started(d2)
            await op.event("driver_connected")
            await asyncio.sleep(0.1)
            self.assertEqual(op.state["robot"]["fault"], "driver_disconnected", "no recovery without an acknowledgement")
            await self.release(op, "a new driver connected")
            await self.cleared(op, "driver_disconnected")
            await asyncio.sleep(0.1)
            s = await op.fresh_state()
            self.assertFalse(s["held"])
            self.assertIsNone(s["robot"]["fault"])
            beat.cancel()
            await self.stop(d2, task2)
            await op.close()
        self.run_async(body())


class DriverBadFramesTest(DriverCase):
    """Garbage, text, wrong-size, oversized and NaN frames are rejected with an event (and a
    Reject frame to the driver); the state stays finite and the server alive."""

    def test_bad_frames(self):
        async def body():
            op = await Client.connect(self.server)
            await op.call({"type": "take_operator", "id": "op"})
            beat = asyncio.ensure_future(self.heartbeats(op))
            d = self.driver(lag=0.002)
            task = await self.started(d)
            await self.release(op)
            n = len(d.joints)

            async def rejected(data, reason):
                await asyncio.sleep(0.15)  # rejection events are at most one per 100 ms
                await d.ws.send(data)
                e = await op.event("driver_frame_rejected")
                self.assertEqual(e["reason"], reason, e)
                await asyncio.sleep(0.05)
                self.assertIn(reason, [r["reason"] for r in d.rejects])
                return e

            await rejected(bytes(range(7)) * 11, "bad_magic")
            await rejected(b"\x01\x02", "short_frame")
            await rejected("{\"q\": [0]}", "text_frame")
            short = ref.encode_measurement(1, time.time(), 0, 0, [0.0] * (n - 1))
            await rejected(short, "wrong_size")
            big = ref.frame(ref.MEASUREMENT, bytes(200_000))
            e = await rejected(big, "oversized")
            self.assertEqual(e["bytes"], len(big))
            await rejected(ref.frame(ref.HELLO, b""), "already_welcomed")
            bad_version = bytearray(ref.encode_measurement(1, time.time(), 0, 0, [0.0] * n))
            bad_version[4] = 9
            await rejected(bytes(bad_version), "unsupported_version")
            # None of these touched the robot.
            s = await op.fresh_state()
            self.assertIsNone(s["robot"]["fault"])
            self.assertFalse(s["held"])
            q_before = s["q"]
            # NaN: rejected, and the robot holds on it without taking it.
            await asyncio.sleep(0.15)
            d.override = lambda seq, q, qdot: ref.encode_measurement(seq, time.time(), 0, 0, q[:3] + [math.nan] + q[4:], qdot)
            e = await op.event("driver_frame_rejected")
            self.assertEqual(e["reason"], "not_finite")
            self.assertIn(d.joints[3], e["message"])
            await self.fault(op, "measurement_not_finite")
            s = await op.fresh_state()
            self.assertTrue(all(math.isfinite(v) for v in s["q"]))
            self.assertLess(max(abs(a - b) for a, b in zip(s["q"], q_before)), 0.01)
            self.assertTrue(s["held"])
            status, _, body_ = self.server.get("/healthz")
            self.assertEqual(status, 200)
            # A driver's own fault bit holds the robot too.
            await self.release(op)
            d.status = ref.STATUS_FAULT
            await self.fault(op, "driver_fault")
            d.status = 0
            await self.release(op)
            beat.cancel()
            await self.stop(d, task)
            await op.close()
        self.run_async(body())


if __name__ == "__main__":
    unittest.main()
