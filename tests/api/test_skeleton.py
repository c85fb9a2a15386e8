#!/usr/bin/env python3
"""Skeleton teleoperation end to end through the real server (docs/protocol.md, skeleton_frame):
the demo motion replayed by clients/replay.py (wrist tracking, self-collision distance), every
input format, a dropped stream, bad input, recording and replay.

    CAPSTACK_SERVER=build/release/bin/capstack-server python3 tests/api/test_skeleton.py [ClassName]
"""
import asyncio
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import ROOT, Client, ServerTest  # noqa: E402

REPLAY = os.path.join(ROOT, "clients", "replay.py")
DEMO = os.path.join(ROOT, "models", "reemh", "demo_motion.jsonl")
ROBOT_SHOULDER = {"left": (0.0, 0.25, 1.34), "right": (0.0, -0.25, 1.34)}  # home torso

# Canonical joints (x forward, y left, z up) of an operator at rest, left arm straight forward.
OPERATOR = {
    "nose": (0.1, 0.0, 1.6), "left_ear": (0.0, 0.07, 1.57), "right_ear": (0.0, -0.07, 1.57),
    "left_shoulder": (0.0, 0.2, 1.4), "right_shoulder": (0.0, -0.2, 1.4),
    "left_elbow": (0.3, 0.2, 1.4), "left_wrist": (0.55, 0.2, 1.4),
    "right_elbow": (0.0, -0.2, 1.1), "right_wrist": (0.05, -0.2, 0.85),
    "left_hip": (0.0, 0.12, 0.9), "right_hip": (0.0, -0.12, 0.9),
}
# Index of each canonical joint in the array formats.
INDEX = {
    "mediapipe_pose": (33, {"nose": 0, "left_ear": 7, "right_ear": 8, "left_shoulder": 11, "right_shoulder": 12, "left_elbow": 13,
                            "right_elbow": 14, "left_wrist": 15, "right_wrist": 16, "left_hip": 23, "right_hip": 24}),
    "coco17": (17, {"nose": 0, "left_ear": 3, "right_ear": 4, "left_shoulder": 5, "right_shoulder": 6, "left_elbow": 7,
                    "right_elbow": 8, "left_wrist": 9, "right_wrist": 10, "left_hip": 11, "right_hip": 12}),
    "body25": (25, {"nose": 0, "left_ear": 18, "right_ear": 17, "left_shoulder": 5, "right_shoulder": 2, "left_elbow": 6,
                    "right_elbow": 3, "left_wrist": 7, "right_wrist": 4, "left_hip": 12, "right_hip": 9}),
    "kinect_v2": (25, {"nose": 3, "left_shoulder": 4, "right_shoulder": 8, "left_elbow": 5, "right_elbow": 9,
                       "left_wrist": 6, "right_wrist": 10, "left_hip": 12, "right_hip": 16}),
}


def to_source(fmt, p, mirror=False):
    """Canonical point -> the format's default camera axes (operator facing the camera)."""
    f, l, u = p
    if mirror:
        l = -l
    if fmt == "kinect_v2":
        return [-l, u, 2.5 - f]          # y up, z out of the sensor; the operator 2.5 m away
    return [l, -u, -f]                   # x = operator's left, y down, z away from the camera


def frame(fmt, stamp, joints=OPERATOR, mirror=False, **extra):
    if fmt == "joints":
        msg = {"type": "skeleton_frame", "format": "joints", "stamp": stamp, "joints": {k: list(v) for k, v in joints.items()}}
    else:
        n, index = INDEX[fmt]
        pts = [[0.0, 0.0, 0.0]] * n
        conf = [0.0] * n
        for name, p in joints.items():
            if name not in index:
                continue
            # A selfie view swaps the sides the tracker reports.
            src = name.replace("left", "@").replace("right", "left").replace("@", "right") if mirror else name
            if src in index:
                pts[index[src]] = to_source(fmt, p, mirror)
                conf[index[src]] = 0.95
        msg = {"type": "skeleton_frame", "format": fmt, "stamp": stamp, "points": pts, "confidence": conf}
    msg.update(extra)
    return msg


def dist(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


class SkeletonServerTest(ServerTest):
    def model(self):
        return json.loads(self.server.get("/api/model")[2])

    async def stream(self, c, fmt, seconds, rate=30.0, start=None, **kw):
        """Send frames of the operator for `seconds` at `rate`; returns the last ack."""
        t0 = start if start is not None else time.time()
        n = max(1, int(seconds * rate))
        a = None
        for i in range(n):
            a = await c.call(dict(frame(fmt, t0 + i / rate, **kw), id=f"f{i}"))
            self.assertEqual(a["type"], "ack", a)
            await asyncio.sleep(1.0 / rate)
        return a


class SkeletonFormatsTest(SkeletonServerTest):
    def test_every_format_drives_the_left_wrist_forward(self):
        async def body():
            c = await self.operator()
            for fmt in ["mediapipe_pose", "coco17", "body25", "kinect_v2", "joints"]:
                await c.call({"type": "skeleton_clear", "id": "clear-" + fmt})
                a = await self.stream(c, fmt, 0.4)
                self.assertEqual(a["targets"], 4, (fmt, a))
                s = await c.fresh_state()
                sk = s["skeleton"]
                self.assertEqual(sk["format"], fmt)
                lw = sk["targets"]["left_wrist"]
                sh = ROBOT_SHOULDER["left"]
                # The operator's arm points straight forward: the target is ahead of the robot's
                # left shoulder at about shoulder height, (nearly) the arm's reach away.
                self.assertGreater(lw[0] - sh[0], 0.4, (fmt, lw))
                self.assertLess(abs(lw[1] - sh[1]), 0.12, (fmt, lw))
                self.assertLess(abs(lw[2] - sh[2]), 0.12, (fmt, lw))
                rw = sk["targets"]["right_wrist"]
                self.assertLess(rw[2], ROBOT_SHOULDER["right"][2] - 0.3, (fmt, rw))  # the right arm hangs
                self.assertIsNotNone(sk["joints"]["left_wrist"])
                self.assertEqual(s["targets"]["skeleton"]["points"]["left_wrist"], lw)
            # A selfie camera: the source "selfie" of the scenario mirrors it back.
            await c.call({"type": "skeleton_clear", "id": "clear-selfie"})
            await self.stream(c, "mediapipe_pose", 0.4, mirror=True, source="selfie")
            s = await c.fresh_state()
            lw = s["skeleton"]["targets"]["left_wrist"]
            self.assertGreater(lw[0] - ROBOT_SHOULDER["left"][0], 0.4, lw)
            self.assertGreater(lw[1], 0.1, "the mirrored frame still moves the robot's LEFT arm")
            # Without the mirror the same frame raises the right arm instead.
            await c.call({"type": "skeleton_clear", "id": "clear-raw"})
            await self.stream(c, "mediapipe_pose", 0.4, mirror=True)
            s = await c.fresh_state()
            self.assertGreater(s["skeleton"]["targets"]["right_wrist"][0], 0.4)
            # skeleton_clear: no skeleton in the state stream, no skeleton targets.
            a = await c.call({"type": "skeleton_clear", "id": "clear"})
            self.assertEqual(a["type"], "ack")
            s = await c.fresh_state()
            self.assertNotIn("skeleton", s)
            self.assertTrue(all(v is None for v in s["targets"]["skeleton"]["points"].values()))
            await c.close()
        self.run_async(body())

    def test_config_and_calibration_over_the_api(self):
        async def body():
            c = await self.operator()
            self.assertEqual(self.model()["skeleton"]["task"], "skeleton")
            a = await c.call({"type": "skeleton_calibrate", "id": 1, "mode": "t_pose"})
            self.assertEqual(a["code"], "invalid_argument", "no frame to calibrate on yet")
            tpose = dict(OPERATOR, left_elbow=(0, 0.5, 1.4), left_wrist=(0, 0.75, 1.4),
                         right_elbow=(0, -0.5, 1.4), right_wrist=(0, -0.75, 1.4))
            await self.stream(c, "joints", 0.2, joints=tpose)
            a = await c.call({"type": "skeleton_calibrate", "id": 2, "mode": "t_pose"})
            self.assertEqual(a["type"], "ack", a)
            self.assertAlmostEqual(a["lengths"]["left_upper"], 0.3, places=6)
            e = await c.event("skeleton_calibrated")
            self.assertEqual(e["mode"], "t_pose")
            a = await c.call({"type": "skeleton_config", "id": 3, "params": {
                "filter": {"min_cutoff": 2.0, "beta": 0.1, "d_cutoff": 1.5}, "max_jump": 0.1, "min_confidence": 0.6,
                "scaling": "arm", "sources": {"kinect": {"up": [0, 1, 0], "forward": [0, 0, -1]}}}})
            self.assertEqual(a["type"], "ack", a)
            self.assertEqual(a["skeleton"]["filter"], {"min_cutoff": 2.0, "beta": 0.1, "d_cutoff": 1.5})
            m = self.model()["skeleton"]
            self.assertEqual(m["scaling"], "arm")
            self.assertEqual(m["min_confidence"], 0.6)
            self.assertIn("kinect", m["sources"])
            s = await c.fresh_state()
            self.assertTrue(s["skeleton"]["calibrated"], "the T-pose calibration survives a config change")
            for bad, word in [({"gating": 1}, "gating"), ({"filter": {"beta": -1}}, "beta"), ({"scaling": "x"}, "scaling"),
                              ({"links": {"torso": "nolink"}}, "nolink")]:
                a = await c.call({"type": "skeleton_config", "id": "bad", "params": bad})
                self.assertEqual(a["type"], "error", bad)
                self.assertIn(word, a["message"])
            self.assertEqual(self.model()["skeleton"]["scaling"], "arm", "a failed config changes nothing")
            a = await c.call({"type": "skeleton_calibrate", "id": 4, "mode": "median"})
            self.assertEqual(a["calibrated"], False)
            await c.close()
        self.run_async(body())


class SkeletonBadInputTest(SkeletonServerTest):
    def test_bad_frames_get_clear_errors(self):
        async def body():
            c = await Client.connect(self.server)
            a = await c.call(dict(frame("coco17", time.time()), id="obs"))
            self.assertEqual(a["code"], "not_operator")
            await c.call({"type": "take_operator", "id": "op"})
            now = time.time()
            mp = frame("mediapipe_pose", now)
            cases = [
                (dict(mp, points=mp["points"][:32], confidence=mp["confidence"][:32]), "invalid_field", "expected 33 keypoints, got 32"),
                (dict(mp, format="openpose"), "invalid_field", "unknown skeleton format 'openpose'"),
                (dict(mp, format=None), "invalid_field", "format"),
                (dict(mp, points=[["NaN", 0, 0]] + mp["points"][1:]), "invalid_field", "points[0][0]: expected a number"),
                (dict(mp, points=[[1e400, 0, 0]] + mp["points"][1:]), None, None),  # Python writes Infinity: parse_error
                (dict(mp, points=[[0, 0]] + mp["points"][1:]), "invalid_field", "points[0]"),
                (dict(mp, confidence=[1.0] * 3), "invalid_field", "confidence: expected one number per point"),
                (dict(mp, confidence=[2.0] * 33), "out_of_range", "confidence"),
                (dict(mp, source="webcam9"), "invalid_field", "unknown source 'webcam9'"),
                (dict(mp, stamp=-1), "out_of_range", "stamp"),
                (dict(mp, stamp="now"), "invalid_field", "stamp"),
                (dict(mp, joints={"left_wrist": [0, 0, 0]}), "invalid_field", "joints: only for format"),
                ({"type": "skeleton_frame", "format": "joints", "joints": {"left_knee": [0, 0, 1]}}, "invalid_field",
                 "unknown joint 'left_knee'"),
                ({"type": "skeleton_frame", "format": "joints", "joints": {}}, "invalid_field", "joints"),
                ({"type": "skeleton_frame", "format": "joints", "joints": {"nose": [0, 0, 1]}, "confidence": {"ear": 1}},
                 "invalid_field", "confidence.ear"),
                ({"type": "skeleton_frame", "format": "coco17", "points": [[0, 0, 0]] * 65}, "invalid_field", "points"),
                ({"type": "skeleton_calibrate", "mode": "a_pose"}, "invalid_field", "mode"),
                ({"type": "skeleton_config", "params": 3}, "invalid_field", "params"),
            ]
            for i, (msg, code, text) in enumerate(cases):
                msg = dict(msg, id=i)
                if code is None:
                    await c.send(json.dumps(msg))  # Infinity: not JSON
                    e = await c.next(lambda m: m.get("type") == "error" and m.get("id") is None)
                    self.assertIn(e["code"], ("parse_error", "out_of_range"))
                    continue
                a = await c.call(msg)
                self.assertEqual(a["type"], "error", (msg, a))
                self.assertEqual(a["code"], code, a)
                self.assertIn(text, a["message"])
            await c.send('{"type": "skeleton_frame", "id": "nan", "format": "coco17", "points": [[NaN, 0, 0]]}')
            e = await c.next(lambda m: m.get("type") == "error" and m.get("code") == "parse_error")
            self.assertIsNotNone(e)
            # Nothing of that reached the robot; a good frame still works.
            s = await c.fresh_state()
            self.assertNotIn("skeleton", s)
            a = await c.call(dict(frame("coco17", time.time()), id="good"))
            self.assertEqual(a["type"], "ack", a)
            # Without the skeleton task on the stack, frames say so.
            a = await c.call({"type": "remove_task", "id": "rm", "name": "skeleton"})
            self.assertEqual(a["type"], "ack")
            a = await c.call(dict(frame("coco17", time.time()), id="no-task"))
            self.assertEqual(a["code"], "unknown_task")
            self.assertIn("skeleton", a["message"])
            await c.close()
        self.run_async(body())


class SkeletonDropTest(SkeletonServerTest):
    def test_a_dropped_stream_makes_the_robot_hold(self):
        async def body():
            c = await self.operator()
            reach = dict(OPERATOR, right_elbow=(0.25, -0.2, 1.25), right_wrist=(0.5, -0.15, 1.3))
            await self.stream(c, "mediapipe_pose", 0.5, joints=reach)
            s = await c.fresh_state()
            self.assertFalse(s["watchdog"])
            self.assertTrue(any(abs(v) > 1e-3 for v in s["qdot"]), "the robot moves towards the operator's pose")
            # The stream stops (lease 0.2 s): the watchdog lapses and the robot holds.
            e = await c.event("watchdog", timeout=5)
            self.assertEqual(e["state"], "lapsed")
            self.assertEqual(e["reason"], "lease_timeout")
            s1 = await c.fresh_state()
            await asyncio.sleep(0.5)
            s2 = await c.fresh_state()
            for s in (s1, s2):
                self.assertTrue(s["watchdog"] and s["held"])
                self.assertTrue(all(v == 0 for v in s["qdot"]))
            self.assertLess(max(abs(a - b) for a, b in zip(s1["q"], s2["q"])), 1e-9, "the robot holds still")
            # The next frame renews the lease: the robot follows again.
            await self.stream(c, "mediapipe_pose", 0.2, joints=reach)
            e = await c.event("watchdog")
            self.assertEqual(e["state"], "recovered")
            await c.close()
        self.run_async(body())


class SkeletonGateTest(SkeletonServerTest):
    """Tracker outliers through the server: rejected before the filter, named in acks and events."""

    def test_outliers_are_rejected_named_and_move_no_target(self):
        async def body():
            c = await self.operator()
            t0 = time.time()
            i = 0

            async def send(joints=OPERATOR, confidence=None):
                nonlocal i
                msg = frame("joints", t0 + i / 30.0, joints=joints)
                if confidence:
                    msg["confidence"] = confidence
                i += 1
                a = await c.call(dict(msg, id=f"g{i}"))
                self.assertEqual(a["type"], "ack", a)
                await asyncio.sleep(1 / 30.0)
                return a

            for _ in range(30):
                await send()
            before = (await c.fresh_state())["skeleton"]["targets"]
            # One frame with the right shoulder 100 m away, then valid frames again.
            a = await send(dict(OPERATOR, right_shoulder=(100.0, -0.2, 1.4)))
            self.assertEqual(a["rejected"], {"right_shoulder": "speed"}, a)
            self.assertEqual(a["targets"], 0, "the torso is an input of every target: all hold")
            self.assertEqual(sorted(a["held"]), sorted(before), a)
            e = await c.event("skeleton_rejected")
            self.assertEqual(e["joints"], {"right_shoulder": "speed"})
            worst = 0.0
            for _ in range(10):
                a = await send()
                self.assertEqual(a["targets"], 4, a)
                self.assertEqual(a["rejected"], {}, a)
                s = (await c.fresh_state())["skeleton"]
                worst = max(worst, max(dist(s["targets"][k], before[k]) for k in before))
            self.assertLess(worst, 0.02, "no target moved more than 2 cm because of the outlier")
            self.assertEqual(s["gate"]["right_shoulder"], "ok")
            self.assertEqual(s["rejections"]["right_shoulder"], 1)
            e = await c.event("skeleton_recovered")
            self.assertEqual(e["joints"], ["right_shoulder"])
            # The left wrist lost for 1 s (confidence 0): held for hold_time, then dropped by name.
            for _ in range(30):
                a = await send(confidence={"left_wrist": 0.0})
                self.assertIn("left_wrist", a["rejected"])
            e = await c.event("skeleton_dropped")
            self.assertEqual(e["joints"], ["left_wrist"])
            self.assertEqual(e["targets"], ["left_wrist"])
            s = await c.fresh_state()
            self.assertEqual(s["skeleton"]["gate"]["left_wrist"], "dropped")
            self.assertIsNone(s["skeleton"]["targets"]["left_wrist"])
            self.assertIsNone(s["targets"]["skeleton"]["points"]["left_wrist"], "the task's target is cleared")
            self.assertEqual(a["targets"], 3, a)
            a = await send()
            self.assertEqual(sorted(a["set"]), sorted(before), "the wrist is back")
            await c.close()
        self.run_async(body())


class SkeletonAcksTest(SkeletonServerTest):
    """An ack reports exactly which targets the frame set; a frame that set none is not counted."""

    def test_partial_and_degenerate_frames(self):
        async def body():
            c = await self.operator()
            t0 = time.time()
            left_arm = {k: OPERATOR[k] for k in ("left_shoulder", "left_elbow", "left_wrist")}
            same = {k: (0.4, 0.5, 1.0) for k in OPERATOR}
            n = 0

            async def send(joints):
                nonlocal n
                n += 1
                a = await c.call(dict(frame("joints", t0 + n / 30.0, joints=joints), id=f"a{n}"))
                self.assertEqual(a["type"], "ack", a)
                return a

            for joints in (left_arm, same):  # before any applied frame
                a = await send(joints)
                self.assertEqual((a["frame"], a["applied"], a["torso"], a["targets"], a["set"]), (0, False, False, 0, []), a)
            s = await c.fresh_state()
            self.assertNotIn("skeleton", s, "nothing applied: no skeleton in the state")
            await c.call({"type": "skeleton_clear", "id": "clear"})
            a = await send(OPERATOR)
            self.assertEqual((a["frame"], a["applied"], a["torso"], a["targets"]), (1, True, True, 4), a)
            self.assertEqual(sorted(a["set"]), ["left_elbow", "left_wrist", "right_elbow", "right_wrist"])
            for joints in (left_arm, same):  # after: the targets hold, the counter does not move
                a = await send(joints)
                self.assertEqual((a["frame"], a["applied"], a["torso"], a["targets"], a["set"]), (1, False, False, 0, []), a)
                self.assertEqual(len(a["held"]), 4, a)
            self.assertEqual(set(a["rejected"]), set(OPERATOR), "identical keypoints jump away: all rejected")
            s = await c.fresh_state()
            self.assertEqual(s["skeleton"]["frames"], 1)
            # Only the left arm's points of a valid frame: the right arm holds, the ack names the left.
            a = await send(dict(OPERATOR, right_elbow=OPERATOR["right_elbow"]))
            self.assertEqual(a["targets"], 4, a)
            msg = frame("joints", t0 + (n + 1) / 30.0)
            msg["confidence"] = {"right_elbow": 0.1}
            a = await c.call(dict(msg, id="partial"))
            self.assertEqual(sorted(a["set"]), ["left_elbow", "left_wrist"], a)
            self.assertEqual(sorted(a["held"]), ["right_elbow", "right_wrist"], a)
            self.assertEqual(a["frame"], 3)
            await c.close()
        self.run_async(body())


# The right forearm folded onto the upper arm (a 175° bend): more than the robot's elbow allows
# (arm_right_4_joint flexes to 2.3 rad); the wrist (weight 1) gets close, the elbow (0.3) stalls.
FOLDED = dict(OPERATOR, right_elbow=(0.0, -0.2, 1.1), right_wrist=(0.02, -0.2, 1.35))


class SkeletonLagTest(SkeletonServerTest):
    def test_the_elbow_at_its_limit_is_named(self):
        async def body():
            c = await self.operator()
            await self.stream(c, "joints", 1.5, joints=FOLDED)
            s = await c.fresh_state()
            lag = s["skeleton"]["lag"]
            self.assertEqual(set(lag), {"left_elbow", "left_wrist", "right_elbow", "right_wrist"})
            pts, cur = s["targets"]["skeleton"]["points"], s["targets"]["skeleton"]["current"]
            self.assertAlmostEqual(lag["right_elbow"]["distance"], dist(pts["right_elbow"], cur["right_elbow"]), delta=0.01)
            self.assertGreater(lag["right_elbow"]["distance"], 0.03, lag)
            self.assertEqual(lag["right_elbow"]["limit"], {"kind": "joint_limit", "joint": "arm_right_4_joint", "side": "upper"}, lag)
            names = [j["name"] for j in self.model()["joints"]]
            self.assertGreater(s["q"][names.index("arm_right_4_joint")], 2.3 - 0.05, "the elbow is at its flexion limit")
            self.assertIsNone(lag["left_wrist"]["limit"], "the straight left arm reaches its target")
            self.assertLess(lag["left_wrist"]["distance"], 0.02, lag)
            await c.close()
        self.run_async(body())


class SkeletonDemoTest(SkeletonServerTest):
    """The demo motion through clients/replay.py; an observer records every state frame."""

    SPEED = 1.0
    TOLERANCE = 0.03      # [m] wrist tracking error where no collision constraint acts (90th percentile; measured 10 mm)
    MAX_ERROR = 0.08      # [m] largest such error (lag in the fastest moves; measured 30 mm)
    MAX_SPAN = 0.75       # forearm roll / wrist joints: at most this fraction of their range (measured ≤ 0.68; before 1.0)
    MAX_AT_LIMIT = 0.05   # and within 0.05 rad of a limit in at most this share of the frames (measured 0; before 21–50 %)
    STALL = 0.02          # [s] server time lost between two state frames (ticks skipped) that counts as a stall
    INPUT_GAP = 0.12      # [s] between two skeleton frames received (the recording is at 30 Hz)
    MAX_STALLS = 40       # more than this: too loaded to judge the tracking

    def test_demo_motion(self):
        async def body():
            model = self.model()
            d_s = {p["index"]: p["d_s"] for p in model["pairs"] if p["b"] is not None}
            obs = await Client.connect(self.server)
            states = []
            done = asyncio.Event()

            async def collect():
                seq = -1
                while not done.is_set():
                    s = obs.state
                    if s is not None and s["seq"] != seq:
                        seq = s["seq"]
                        states.append(s)
                    await asyncio.sleep(0.004)
            collector = asyncio.ensure_future(collect())
            proc = await asyncio.create_subprocess_exec(
                sys.executable, REPLAY, "--url", self.server.url(), "--speed", str(self.SPEED), DEMO,
                stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT)
            out, _ = await asyncio.wait_for(proc.communicate(), 100)
            await asyncio.sleep(0.3)
            done.set()
            await collector
            self.assertEqual(proc.returncode, 0, out.decode())
            sk = [s for s in states if "skeleton" in s]
            self.assertGreater(len(sk), 200, "state frames during the replay")
            with open(DEMO) as f:
                frames = sum('"skeleton_frame"' in line for line in f)
            self.assertEqual(sk[-1]["skeleton"]["frames"], frames)
            self.assertTrue(sk[-1]["skeleton"]["calibrated"], "the recording calibrates on its T-pose")
            # 1. Self-collision: every evaluated self pair keeps d >= d_s - 1 mm.
            min_margin, worst = 1.0, None
            active_frames = 0
            for s in sk:
                active_frames += any(p["active"] for p in s["pairs"])
                for p in s["pairs"]:
                    if p["i"] in d_s and p["d"] - d_s[p["i"]] < min_margin:
                        min_margin, worst = p["d"] - d_s[p["i"]], (p["name"], p["d"], s["time"])
            print(f"\n  demo motion: {len(sk)} state frames; min self distance - d_s = {min_margin * 1000:.1f} mm at {worst}; "
                  f"collision constraints active in {active_frames} frames", file=sys.stderr)
            self.assertGreaterEqual(min_margin, -0.001, worst)
            self.assertGreater(active_frames, 20, "the motion provokes self-collisions (constraints become active)")
            # 2. Tracking where the motion is reachable and collision-free: no active row on the
            # collision level (and none for 0.5 s before), the wrist target not clamped to the
            # reach sphere. Joint limits are not excluded: a straight operator arm is a straight
            # robot arm, its elbow at the limit, and still reachable.
            # Stalls are excluded the same way: on a loaded machine the server can lose ticks (its
            # clock runs ahead of tick time) and the replay can be starved (frames arrive in bursts),
            # and the wrist then lags for reasons that are not the controller's (seen: 0.3 s of each).
            errors = []
            last_active = -1.0
            stalls = 0
            prev = None
            for s in sk:
                stalled = prev is not None and (
                    (s["stamp"] - prev["stamp"]) - (s["time"] - prev["time"]) > self.STALL or
                    s["skeleton"]["received"] - prev["skeleton"]["received"] > self.INPUT_GAP)
                stalls += stalled
                prev = s
                if s["levels"][1]["active"] or s["held"] or stalled:
                    last_active = s["time"]
                    continue
                if s["time"] - last_active < 0.5:  # the wrist is still catching up after a constraint released
                    continue
                pts, cur = s["targets"]["skeleton"]["points"], s["targets"]["skeleton"]["current"]
                for side in ("left", "right"):
                    if pts[side + "_wrist"] is None or s["skeleton"]["clamped"][side + "_wrist"]:
                        continue
                    errors.append(dist(pts[side + "_wrist"], cur[side + "_wrist"]))
            errors.sort()
            if stalls > self.MAX_STALLS:
                # Too starved to judge tracking; the other checks still run.
                print(f"  wrist tracking not judged: {stalls} stalls of the server or the replay (machine overloaded)",
                      file=sys.stderr)
            else:
                self.assertGreater(len(errors), 100, "enough unconstrained samples")
                p50, p90, worst_e = errors[len(errors) // 2], errors[int(0.9 * len(errors))], errors[-1]
                print(f"  wrist tracking (unconstrained, {len(errors)} samples, {stalls} stalls excluded): "
                      f"median {p50 * 1000:.1f} mm, 90% {p90 * 1000:.1f} mm, max {worst_e * 1000:.1f} mm", file=sys.stderr)
                self.assertLess(p90, self.TOLERANCE)
                self.assertLess(worst_e, self.MAX_ERROR)
            # 3. The arm looks like the operator's: no joint sweeps its range or sits at a limit. The
            # forearm roll and wrist joints are free of the skeleton's points; they used to be dragged
            # by the yielded hand tasks (held where the hand was at each frame) and wound up to their
            # limits (forearm roll ±2 rad, at a limit a quarter of the time). The elbow (joint 4) may
            # be at its limit: a straight operator arm is a straight robot arm.
            index = {j["name"]: j["index"] for j in model["joints"]}
            limits = {j["name"]: (j["lower"], j["upper"]) for j in model["joints"]}
            report = []
            for side in ("left", "right"):
                for k in (5, 6, 7):  # (joint 3, the upper-arm roll, still swings when the arm is straight: not asserted)
                    name = f"arm_{side}_{k}_joint"
                    lo, hi = limits[name]
                    v = [st["q"][index[name]] for st in sk]
                    at_limit = [x < lo + 0.05 or x > hi - 0.05 for x in v]
                    longest, run = 0, 0
                    for a in at_limit:
                        run = run + 1 if a else 0
                        longest = max(longest, run)
                    span, share = max(v) - min(v), sum(at_limit) / len(v)
                    report.append(f"{name} {min(v):+.2f}..{max(v):+.2f} ({share * 100:.0f}% at a limit)")
                    self.assertLess(span, self.MAX_SPAN * (hi - lo), f"{name} sweeps {span:.2f} of {hi - lo:.2f} rad")
                    self.assertLess(share, self.MAX_AT_LIMIT, f"{name} at a limit in {share * 100:.0f}% of the frames")
                    self.assertLess(longest / 60.0, 1.0, f"{name} pinned at a limit for {longest / 60.0:.1f} s")
            print("  joint excursion: " + "; ".join(report), file=sys.stderr)
            # 4. At the end the operator rests: the wrists converge onto their targets.
            s = await obs.fresh_state()
            pts, cur = s["targets"]["skeleton"]["points"], s["targets"]["skeleton"]["current"]
            await obs.close()
            for side in ("left", "right"):
                self.assertLess(dist(pts[side + "_wrist"], cur[side + "_wrist"]), 0.02, side)
        self.run_async(body())


class SkeletonRecordTest(SkeletonServerTest):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.file = os.path.join(self.dir.name, "rec.jsonl")
        self.args = ("--record", self.file)
        super().setUp()

    def tearDown(self):
        super().tearDown()
        self.dir.cleanup()

    def test_record_then_replay(self):
        async def body():
            c = await self.operator()
            await self.stream(c, "coco17", 0.5)
            a = await c.call({"type": "set_object", "id": "o", "name": "ball", "position": [0.5, 0, 1.0]})
            self.assertEqual(a["type"], "ack")
            a = await c.call({"type": "set_targets", "id": "t", "targets": {"left_wrist": {"position": [0.3, 0.3, 1.0]}}})
            self.assertEqual(a["type"], "ack")
            a = await c.call(dict(frame("coco17", time.time()), id="bad", format="nope"))
            self.assertEqual(a["type"], "error")  # rejected: not recorded
            await c.call({"type": "heartbeat", "id": "hb"})  # not an input stream: not recorded
            await c.close()
        self.run_async(body())
        self.assertEqual(self.server.stop(), 0)
        with open(self.file) as f:
            lines = [json.loads(l) for l in f]
        self.assertEqual(lines[0]["recording"], "capstack")
        self.assertEqual(lines[0]["version"], 1)
        recs = lines[1:]
        types = [r["msg"]["type"] for r in recs]
        self.assertEqual(types.count("skeleton_frame"), 15)
        self.assertEqual(types[-2:], ["set_object", "set_targets"])
        ts = [r["t"] for r in recs]
        self.assertEqual(ts[0], 0.0)
        self.assertEqual(ts, sorted(ts))
        self.assertGreater(ts[-1], 0.3)
        self.assertTrue(all("id" not in r["msg"] for r in recs))
        # Replay it into a fresh server, twice as fast.
        from test_server import Server
        self.server = Server()
        r = subprocess.run([sys.executable, REPLAY, "--url", self.server.url(), "--speed", "2", self.file],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("errors 0", r.stderr)
        status, _, body = self.server.get("/api/state")
        state = json.loads(body)
        self.assertEqual(state["skeleton"]["frames"], 15)
        self.assertIn("ball", [o["name"] for o in state["objects"]])
        # A broken recording: replay.py says where and fails.
        bad = os.path.join(self.dir.name, "bad.jsonl")
        with open(bad, "w") as f:
            f.write(json.dumps(lines[0]) + "\n{\"t\": 0.1}\n")
        r = subprocess.run([sys.executable, REPLAY, "--url", self.server.url(), bad], capture_output=True, text=True, timeout=60)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("bad.jsonl:2", r.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
