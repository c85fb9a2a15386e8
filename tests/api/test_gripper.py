#!/usr/bin/env python3
"""The gripper command (docs/protocol.md, gripper): with the scenario's gripper joints it drives
them through the posture task; without, it is a `gripper` event for a driver or client.

    CAPSTACK_SERVER=build/release/bin/capstack-server python3 tests/api/test_gripper.py [ClassName]
"""
import asyncio
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import SCENARIO, SERVER, Client, ServerTest  # noqa: E402

FINGER = "gripper_right_finger_joint"
FINGER_LINK = """
  <link name="gripper_right_finger_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="gripper_right_finger_joint" type="prismatic">
    <parent link="arm_right_tool_link"/>
    <child link="gripper_right_finger_link"/>
    <origin xyz="0 0 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.045" effort="20" velocity="0.2"/>
  </joint>
</robot>"""


def gripper_scenario(directory, grippers):
    """The bundled robot with a one-finger gripper on its right tool link, the given grippers
    section, in `directory`."""
    with open(SCENARIO) as f:
        doc = json.load(f)
    base = os.path.dirname(SCENARIO)
    with open(os.path.join(base, doc["robot"]["urdf"])) as f:
        urdf = f.read().replace("</robot>", FINGER_LINK)
    with open(os.path.join(directory, "robot.urdf"), "w") as f:
        f.write(urdf)
    doc["robot"]["urdf"] = "robot.urdf"
    for k in ("capsules", "srdf"):
        doc["robot"][k] = os.path.join(base, doc["robot"][k])
    doc.pop("perception", None)
    for level in doc["stack"]:
        for t in level:
            if t["type"] == "posture":
                t["gain"] = 5  # the finger's approach rate (the joint's velocity limit bounds it too)
    doc["grippers"] = grippers
    path = os.path.join(directory, "scenario.json")
    with open(path, "w") as f:
        json.dump(doc, f)
    return path


class GripperJointsTest(ServerTest):
    """The scenario maps right_wrist to a finger joint: the command moves the joint."""

    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="capstack-gripper-")
        self.args = ("--scenario", gripper_scenario(self.dir, {"right_wrist": {"joints": {FINGER: [0.0, 0.04]}}}))
        super().setUp()

    def tearDown(self):
        super().tearDown()
        shutil.rmtree(self.dir, ignore_errors=True)

    async def finger_reaches(self, c, index, want, seconds=4.0):
        end = time.time() + seconds
        while time.time() < end:
            await c.send({"type": "heartbeat"})
            await asyncio.sleep(0.05)
            if abs(c.state["q"][index] - want) < 1e-3:
                return
        self.fail(f"the finger at {c.state['q'][index]}, not {want}")

    def test_the_command_drives_the_gripper_joints(self):
        self.assertIn("gripper of 'right_wrist': 1 joint through posture task 'posture'", "".join(self.server.log))
        model = json.loads(self.server.get("/api/model")[2])
        index = [j["name"] for j in model["joints"]].index(FINGER)

        async def body():
            op = await self.operator()
            watcher = await Client.connect(self.server)
            s = await op.fresh_state()
            self.assertAlmostEqual(s["q"][index], 0.0, places=6)
            a = await op.call({"type": "gripper", "id": "g1", "task": "right_wrist", "value": 0.75})
            self.assertEqual(a["type"], "ack", a)
            self.assertAlmostEqual(a["joints"][FINGER], 0.03)
            e = await watcher.event("gripper")
            self.assertEqual((e["task"], e["value"], e["session"]), ("right_wrist", 0.75, op.hello["session"]))
            self.assertAlmostEqual(e["joints"][FINGER], 0.03)
            await self.finger_reaches(op, index, 0.03)
            wrist = op.state["targets"]["right_wrist"]
            self.assertLess(sum((a - b) ** 2 for a, b in zip(wrist["current"], wrist["position"])) ** 0.5, 0.01,
                            "the hand stays at its target while the finger closes")
            self.assertEqual((await op.call({"type": "gripper", "id": "g2", "task": "right_wrist", "value": 0}))["type"], "ack")
            self.assertEqual((await watcher.event("gripper"))["joints"], {FINGER: 0.0})
            await self.finger_reaches(op, index, 0.0)
            # A hand without gripper joints in the scenario: an event only, nothing moves.
            a = await op.call({"type": "gripper", "id": "g3", "task": "left_wrist", "value": 1})
            self.assertEqual((a["type"], a["joints"]), ("ack", {}), a)
            e = await watcher.event("gripper")
            self.assertEqual((e["task"], e["value"], e["joints"]), ("left_wrist", 1, {}))
            await op.close()
            await watcher.close()
        self.run_async(body())

    def test_bad_grippers_sections_are_clear_startup_errors(self):
        cases = [
            ({"right_hand": {"joints": {FINGER: [0, 0.04]}}}, "grippers.right_hand: no task 'right_hand' in the stack"),
            ({"right_wrist": {"joints": {"no_joint": [0, 0.04]}}}, "grippers.right_wrist.joints.no_joint: not a joint of the model"),
            ({"right_wrist": {"joints": {FINGER: [0, 0.5]}}}, "grippers.right_wrist.joints.gripper_right_finger_joint: 0.500000 is outside the joint's limits"),
            ({"right_wrist": {"joints": {FINGER: [0]}}}, "joints.gripper_right_finger_joint: expected [open, closed]"),
            ({"right_wrist": {"joints": {FINGER: [0, 0.04]}, "posture": "left_wrist"}},
             "grippers.right_wrist.posture: 'left_wrist' is not a posture task of the stack"),
            ({"right_wrist": {"joints": {FINGER: [0, 0.04]}, "speed": 1}}, "grippers.right_wrist.speed: unknown field"),
        ]
        for section, message in cases:
            path = gripper_scenario(self.dir, section)
            r = subprocess.run([SERVER, "--port", "0", "--scenario", path], capture_output=True, text=True, timeout=60)
            self.assertNotEqual(r.returncode, 0, section)
            self.assertIn(message, r.stderr, section)


class GripperEventTest(ServerTest):
    """The bundled robot has no gripper: the command is broadcast as an event; bad input is refused."""

    def test_event_without_gripper_joints_and_bad_input(self):
        async def body():
            op = await self.operator()
            watcher = await Client.connect(self.server)
            q0 = (await op.fresh_state())["q"]
            a = await op.call({"type": "gripper", "id": 1, "task": "right_wrist", "value": 0.4})
            self.assertEqual((a["type"], a["task"], a["value"], a["joints"]), ("ack", "right_wrist", 0.4, {}), a)
            e = await watcher.event("gripper")
            self.assertEqual((e["task"], e["value"], e["joints"], e["session"]), ("right_wrist", 0.4, {}, op.hello["session"]))
            bad = [
                ({"task": "right_wrist", "value": 1.5}, "out_of_range", "value: must be in [0, 1]"),
                ({"task": "right_wrist", "value": -0.1}, "out_of_range", "value: must be in [0, 1]"),
                ({"task": "right_wrist", "value": "closed"}, "invalid_field", "value: expected a number"),
                ({"task": "right_wrist"}, "invalid_field", "value: missing"),
                ({"value": 0.5}, "invalid_field", "task: missing"),
                ({"task": "right_wrist", "value": 0.5, "hand": "right"}, "invalid_field", "hand: unknown field (gripper takes task, value)"),
                ({"task": "no_such_task", "value": 0.5}, "unknown_task", "no task 'no_such_task'"),
            ]
            for k, (fields, code, message) in enumerate(bad):
                a = await op.call({"type": "gripper", "id": f"bad{k}", **fields})
                self.assertEqual((a["type"], a["code"]), ("error", code), (fields, a))
                self.assertIn(message, a["message"], fields)
            a = await watcher.call({"type": "gripper", "id": "obs", "task": "right_wrist", "value": 1})
            self.assertEqual((a["type"], a["code"]), ("error", "not_operator"), a)
            # Only the one good command was broadcast; the server runs on, nothing moved.
            await asyncio.sleep(0.2)
            self.assertFalse(any(m.get("event") == "gripper" for m in watcher.backlog if m.get("type") == "event"))
            self.assertEqual((await op.call({"type": "heartbeat", "id": "hb"}))["type"], "ack")
            s = await op.fresh_state()
            self.assertLess(max(abs(a - b) for a, b in zip(s["q"], q0)), 1e-3)
            await op.close()
            await watcher.close()
        self.run_async(body())


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1] + sys.argv[1:], verbosity=2)
