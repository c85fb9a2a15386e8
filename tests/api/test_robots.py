#!/usr/bin/env python3
"""Bring your own robot (docs/robots.md): capstack-init writes a scenario from a URDF and
capstack-server --urdf starts on the same scenario generated in memory; a self-collision drive
(the tip's pose task pulled into the robot's own base) over the WebSocket, every state frame
checked from its own numbers: min over enabled self pairs of d - d_s >= -1 mm with d computed
here from the streamed capsules (tests/api/test_motion_quality.py's geometry), and every joint
inside its /api/model limits. FK against KDL is tests/unit/robots_test.cpp (RobotInitShared.*).

The Panda and UR5 of ../shared/models/example-robot-data; those classes skip when it is absent.
RobotsBundledTest runs on the bundled robot (skeleton mapped, continuous-joint report, errors).

    CAPSTACK_SERVER=build/release/bin/capstack-server CAPSTACK_INIT=build/release/bin/capstack-init \\
        /usr/bin/python3 tests/api/test_robots.py [ClassName]
"""
import asyncio
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import ROOT, SERVER, Client, Server  # noqa: E402
from test_motion_quality import segment_segment_distance  # noqa: E402

INIT = os.environ.get("CAPSTACK_INIT", os.path.join(os.path.dirname(SERVER), "capstack-init"))
ERD = os.path.normpath(os.path.join(ROOT, "..", "shared", "models", "example-robot-data"))
STREAM_RATE = 500
MARGIN_TOLERANCE = 1e-3   # m: d - d_s >= -1 mm
LIMIT_TOLERANCE = 1e-6    # rad or m, beyond the 9-digit rounding of the frames
DRIVE_SECONDS = 3.0


class Recorder(Client):
    def __init__(self, ws):
        super().__init__(ws)
        self.log = []

    def on_state(self, m):
        super().on_state(m)
        self.log.append(m)


class RobotCase(unittest.TestCase):
    urdf = srdf = None   # relative to ERD
    tip = None           # the pose task capstack-init puts on the chain tip
    drive_to = None      # world target for the tip: inside the robot's base

    def setUp(self):
        if not os.path.isdir(ERD):
            self.skipTest(f"{ERD} is absent (shared test inputs not checked out)")
        self.tmp = tempfile.TemporaryDirectory()

    def tearDown(self):
        self.tmp.cleanup()

    def init_args(self):
        return [os.path.join(ERD, self.urdf), "--srdf", os.path.join(ERD, self.srdf)]

    def test_init_and_server_drive(self):
        # capstack-init writes the scenario (after loading it as the server does).
        out = os.path.join(self.tmp.name, "robot.scenario.json")
        env = dict(os.environ, CAPSTACK_CACHE_DIR=os.path.join(self.tmp.name, "cache"))
        r = subprocess.run([INIT, *self.init_args(), "-p", f"example-robot-data={ERD}", "-o", out],
                           capture_output=True, text=True, timeout=60, env=env)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertIn(f"pose tasks on {self.tip}", r.stdout)
        self.assertIn("wrote " + out, r.stdout)
        with open(out) as f:
            written = json.load(f)
        pkg = written["robot"]["packages"]["example-robot-data"]
        self.assertEqual(os.path.normpath(os.path.join(self.tmp.name, pkg)), ERD)

        # capstack-server --urdf on the same inputs: the same stack, from memory.
        server = Server("--urdf", os.path.join(ERD, self.urdf), "--srdf", os.path.join(ERD, self.srdf),
                            "--package", f"example-robot-data={ERD}", "--stream-rate", str(STREAM_RATE), "--lease-timeout", "1.0")
        try:
            log = "".join(server.log)
            self.assertIn("generated from", log)
            status, _, raw = server.get("/api/model")
            self.assertEqual(status, 200)
            model = json.loads(raw)
            names = [[t["name"] for t in level] for level in model["stack"]]
            self.assertEqual(names, [[t["name"] for t in level] for level in written["stack"]])
            self.assertFalse(model["skeleton"]["enabled"])
            self.assertIn("chain tip", model["skeleton"]["disabled_reason"])
            frames = asyncio.run(asyncio.wait_for(self.drive(server), 60))
        finally:
            code = server.stop()
        self.assertEqual(code, 0, "".join(server.log))
        self.check(model, frames)

    async def drive(self, server):
        c = await Recorder.connect(server)
        a = await c.call({"type": "subscribe", "id": "sub", "state": True, "events": False, "rate": STREAM_RATE})
        self.assertEqual(a["type"], "ack", a)
        a = await c.call({"type": "take_operator", "id": "op"})
        self.assertEqual(a["type"], "ack", a)
        n0 = len(c.log)
        a = await c.call({"type": "set_targets", "id": "t", "targets": {self.tip: {"position": self.drive_to}}})
        self.assertEqual(a["type"], "ack", a)
        end = time.time() + DRIVE_SECONDS
        while time.time() < end:
            await c.send({"type": "heartbeat"})
            await asyncio.sleep(0.05)
        frames = c.log[n0:]
        # A skeleton frame is refused on a robot the skeleton cannot be mapped onto.
        e = await c.call({"type": "skeleton_frame", "id": "sk", "format": "joints", "joints": {"nose": [0, 0, 1]}})
        self.assertEqual((e["type"], e["code"]), ("error", "skeleton_disabled"), e)
        await c.close()
        return frames

    def check(self, model, frames):
        self.assertGreater(len(frames), 0.5 * STREAM_RATE * DRIVE_SECONDS, "too few state frames")
        caps = {c["name"]: i for i, c in enumerate(model["capsules"])}
        pairs = [p for p in model["pairs"] if p["enabled"] and p["b"] is not None]
        self.assertGreater(len(pairs), 0)
        joints = model["joints"]
        margin, worst, over, over_joint, held = math.inf, None, 0.0, None, 0
        for s in frames:
            held += 1 if s["held"] else 0
            for p in pairs:
                A, B = s["capsules"][caps[p["a"]]], s["capsules"][caps[p["b"]]]
                m = segment_segment_distance(A[0:3], A[3:6], B[0:3], B[3:6]) - A[6] - B[6] - p["d_s"]
                if m < margin:
                    margin, worst = m, p["name"]
            for j, q in zip(joints, s["q"]):
                lo = j["lower"] if j["lower"] is not None else -math.inf
                hi = j["upper"] if j["upper"] is not None else math.inf
                o = max(q - hi, lo - q)
                if o > over:
                    over, over_joint = o, j["name"]
        tip = frames[-1]["links"][[l["name"] for l in model["links"]].index(self.tip)][0:3]
        print(f"\nrobots: {type(self).__name__}: {len(frames)} frames, {len(pairs)} enabled self pairs, min d - d_s "
              f"{margin * 1e3:.2f} mm ({worst}), largest limit overshoot {over:.2e} ({over_joint}), held {held}, "
              f"tip {self.tip} at {[round(x, 3) for x in tip]} for target {self.drive_to}", flush=True)
        self.assertGreaterEqual(margin, -MARGIN_TOLERANCE, f"{worst} at {margin * 1e3:.2f} mm")
        # The drive reached the collision constraints (a pair within its d_i), else it tested nothing.
        self.assertLess(margin, 0.12 - 0.03, "no self pair came within d_i: the drive did not test avoidance")
        self.assertLessEqual(over, LIMIT_TOLERANCE, over_joint)
        self.assertEqual(held, 0, "frames held (watchdog, estop or a failed solve)")


class RobotsPandaTest(RobotCase):
    urdf = "robots/panda_description/urdf/panda.urdf"
    srdf = "robots/panda_description/srdf/panda.srdf"
    tip = "panda_hand_tcp"
    drive_to = [0.15, 0.0, 0.1]


class RobotsUr5Test(RobotCase):
    urdf = "robots/ur_description/urdf/ur5_robot.urdf"
    srdf = "robots/ur_description/srdf/ur5.srdf"
    tip = "wrist_3_link"
    drive_to = [0.05, 0.05, 0.05]


del RobotCase  # not a test class of its own


class RobotsBundledTest(unittest.TestCase):
    """capstack-server --urdf on the bundled robot (no ../shared needed)."""

    def test_urdf_bundled(self):
        urdf = os.path.join(ROOT, "models", "reemh", "reemh.urdf")
        server = Server("--urdf", urdf, "--srdf", os.path.join(ROOT, "models", "reemh", "reemh.srdf"),
                            "--capsules", os.path.join(ROOT, "models", "reemh", "capsules.json"))
        try:
            model = json.loads(server.get("/api/model")[2])
        finally:
            self.assertEqual(server.stop(), 0, "".join(server.log))
        # Two arms: the skeleton is mapped onto them, with its multi-point task and the tips yielded.
        self.assertTrue(model["skeleton"]["enabled"])
        self.assertEqual(model["skeleton"]["links"]["torso"], "torso_2_link")
        self.assertEqual(model["skeleton"]["links"]["left"]["wrist"], "arm_left_7_link")
        self.assertIn("skeleton", [t["name"] for level in model["stack"] for t in level])
        for j in model["joints"]:
            self.assertEqual(j["continuous"], j["type"] == "continuous")
            if not j["continuous"]:
                self.assertIsNotNone(j["lower"], j)

    def test_bad_urdf_names_the_file(self):
        r = subprocess.run([SERVER, "--port", "0", "--urdf", "/nonexistent/robot.urdf"], capture_output=True, text=True, timeout=30)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("/nonexistent/robot.urdf", r.stderr + r.stdout)
        r = subprocess.run([SERVER, "--port", "0", "--urdf", os.path.join(ROOT, "models", "reemh", "reemh.urdf"), "--tips", "nope_link"],
                           capture_output=True, text=True, timeout=30)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("--tips: unknown link 'nope_link'", r.stderr + r.stdout)


if __name__ == "__main__":
    unittest.main()
