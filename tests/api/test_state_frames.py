#!/usr/bin/env python3
"""API tests for state-frame fields used by visualisers: link poses and object slots.

    CAPSTACK_SERVER=build/release/bin/capstack-server python3 tests/api/test_state_frames.py [ClassName]
"""
import json
import math
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import Client, ServerTest  # noqa: E402


def rotate(q, v):
    """Rotate v by the unit quaternion q = [x, y, z, w]."""
    x, y, z, w = q
    # t = 2 q_vec × v; v' = v + w t + q_vec × t
    tx = 2 * (y * v[2] - z * v[1])
    ty = 2 * (z * v[0] - x * v[2])
    tz = 2 * (x * v[1] - y * v[0])
    return [v[0] + w * tx + (y * tz - z * ty),
            v[1] + w * ty + (z * tx - x * tz),
            v[2] + w * tz + (x * ty - y * tx)]


def link_point(pose, p_L):
    r = rotate(pose[3:7], p_L)
    return [pose[0] + r[0], pose[1] + r[1], pose[2] + r[2]]


class LinksTest(ServerTest):
    def check_frame(self, model, s):
        links = s["links"]
        self.assertEqual(len(links), len(model["links"]))
        for pose in links:
            self.assertEqual(len(pose), 7)
            self.assertAlmostEqual(math.sqrt(sum(c * c for c in pose[3:7])), 1.0, places=6)
        # The root link is the world frame.
        root = [i for i, l in enumerate(model["links"]) if l["parent"] is None]
        self.assertEqual(len(root), 1)
        for a, b in zip(links[root[0]], [0, 0, 0, 0, 0, 0, 1]):
            self.assertAlmostEqual(a, b, places=9)
        # Every capsule's segment, mapped through its link's pose, is where the frame says it is.
        index = {l["name"]: i for i, l in enumerate(model["links"])}
        for c, cap in zip(model["capsules"], s["capsules"]):
            pose = links[index[c["link"]]]
            for p_L, p_W in ((c["a"], cap[0:3]), (c["b"], cap[3:6])):
                for got, want in zip(link_point(pose, p_L), p_W):
                    self.assertAlmostEqual(got, want, places=5, msg=c["name"])

    def test_link_poses(self):
        async def body():
            status, _, raw = self.server.get("/api/model")
            self.assertEqual(status, 200)
            model = json.loads(raw)
            c = await self.operator()
            s0 = await c.fresh_state()
            self.check_frame(model, s0)
            # Move the arm: the link poses follow and stay consistent with the capsules.
            joints = [j["name"] for j in model["joints"]]
            moved = {j: 0.6 for j in joints if "arm_right" in j}
            self.assertTrue(moved)
            a = await c.call({"type": "set_joint_positions", "id": 1, "positions": moved})
            self.assertEqual(a["type"], "ack", a)
            s1 = await c.fresh_state()
            self.check_frame(model, s1)
            index = {l["name"]: i for i, l in enumerate(model["links"])}
            tool = [n for n in index if "arm_right" in n][-1]
            self.assertNotEqual(s0["links"][index[tool]], s1["links"][index[tool]])
            await c.close()
        self.run_async(body())


class ObjectSlotTest(ServerTest):
    def test_slot_matches_ack(self):
        async def body():
            c = await self.operator()
            slots = {}
            for i, name in enumerate(["a", "b", "c"]):
                a = await c.call({"type": "set_object", "id": i, "name": name, "position": [2.0, 2.0, 0.5 * i]})
                self.assertEqual(a["type"], "ack", a)
                slots[name] = a["slot"]
            self.assertEqual(len(set(slots.values())), 3)
            await c.call({"type": "remove_object", "id": 10, "name": "a"})
            a = await c.call({"type": "set_object", "id": 11, "name": "d", "position": [2.0, -2.0, 0.5]})
            slots["d"] = a["slot"]
            del slots["a"]
            s = await c.fresh_state()
            self.assertEqual({o["name"]: o["slot"] for o in s["objects"]}, slots)
            await c.close()
        self.run_async(body())


if __name__ == "__main__":
    unittest.main()
