#!/usr/bin/env python3
"""API tests for the robot backends (docs/configuration.md, "Robot backends"): the MuJoCo backend
behind the real server, the commanded and measured state in the stream, and a robot fault —
here a robot too weak to follow, so that its tracking error passes the bound — holding the robot
until release_estop acknowledges it (docs/protocol.md, "Robot faults").

    CAPSTACK_SERVER=build/release/bin/capstack-server python3 tests/api/test_robot_backend.py [ClassName]
"""
import asyncio
import json
import os
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import SCENARIO, Client, ServerTest  # noqa: E402


def scenario_with(robot_keys):
    """The bundled scenario with its paths made absolute and extra robot keys, in a temp file."""
    with open(SCENARIO) as f:
        doc = json.load(f)
    base = os.path.dirname(SCENARIO)
    for k in ("urdf", "capsules", "srdf"):
        doc["robot"][k] = os.path.join(base, doc["robot"][k])
    doc.pop("perception", None)
    doc["robot"].update(robot_keys)
    f = tempfile.NamedTemporaryFile("w", suffix=".json", delete=False)
    json.dump(doc, f)
    f.close()
    return f.name


class RobotMujocoTest(ServerTest):
    args = ("--backend", "mujoco")

    def test_closed_loop_state(self):
        async def body():
            op = await self.operator()
            self.assertIn("MuJoCo", op.hello["model"]["backend"], op.hello)
            s = await op.fresh_state()
            r = s["robot"]
            self.assertTrue(r["measured"])
            self.assertIsNone(r["fault"])
            self.assertEqual(len(s["q_commanded"]), len(s["q"]))
            self.assertEqual(len(r["qdot_measured"]), len(s["q"]))
            self.assertLess(r["tracking_error"], 0.01)
            q0 = s["q"]
            keep = asyncio.ensure_future(self.keepalive(op, 2.0))
            worst = 0.0
            end = time.time() + 1.5
            while time.time() < end:
                await op.send({"type": "set_targets", "targets": {"left_wrist": {"position": [0.45, 0.35, 1.15]}}})
                await asyncio.sleep(0.02)
                worst = max(worst, op.state["robot"]["tracking_error"])
                self.assertIsNone(op.state["robot"]["fault"])
            keep.cancel()
            s = await op.fresh_state()
            moved = max(abs(a - b) for a, b in zip(s["q"], q0))
            self.assertGreater(moved, 0.05, "the simulated robot follows the targets")
            self.assertLess(worst, 0.01)
            self.assertTrue(any(abs(v) > 0 for v in s["robot"]["qdot_measured"]) or moved > 0)
            await op.close()
        self.run_async(body())


class RobotMujocoFaultTest(ServerTest):
    # Servos of 0.05 N m cannot hold the arms against gravity: they fall, the tracking error
    # passes 0.02 rad.
    def setUp(self):
        self.scenario = scenario_with({"backend": "mujoco", "tracking_limit": 0.02, "mujoco": {"effort": 0.05}})
        self.args = ("--scenario", self.scenario)
        super().setUp()

    def tearDown(self):
        super().tearDown()
        os.unlink(self.scenario)

    def test_fault_holds_until_acknowledged(self):
        async def body():
            op = await self.operator()
            keep = asyncio.ensure_future(self.keepalive(op, 8.0))
            e = await op.event("robot_fault", timeout=5.0)
            self.assertEqual(e["cause"], "tracking_error")
            self.assertIsNotNone(e["joint"])
            self.assertGreater(e["value"], 0.02)
            s = await op.fresh_state()
            self.assertTrue(s["held"])
            self.assertEqual(s["robot"]["fault"], "tracking_error")
            self.assertTrue(all(v == 0 for v in s["qdot"]))
            # The fault stays latched, also once the arms lie still at their limits.
            await asyncio.sleep(0.5)
            self.assertEqual((await op.fresh_state())["robot"]["fault"], "tracking_error")
            # Only an explicit acknowledgement clears it, and only once the measurement is good.
            acked = None
            for i in range(100):
                r = await op.call({"type": "release_estop", "id": i})
                if r["type"] == "ack":
                    acked = r
                    break
                self.assertEqual(r["code"], "robot_fault", r)
                await asyncio.sleep(0.05)
            self.assertIsNotNone(acked, "the arms came to rest: the measurement is good again")
            cleared = await op.event("robot_fault_cleared")
            self.assertEqual(cleared["cause"], "tracking_error")
            keep.cancel()
            await op.close()
        self.run_async(body())


if __name__ == "__main__":
    unittest.main()
