#!/usr/bin/env python3
"""API tests for the robot's drawable geometry (docs/protocol.md, "GET /api/model" and "Meshes"):
the links' kinematics (forward kinematics from /api/model alone equals the streamed link poses),
their visual elements and collision meshes, and GET /api/meshes/<id> — only the files the model
references, by id, with their content type; unknown ids and traversal attempts get a JSON 404.
The UR5 and the Panda of ../shared/models/example-robot-data (skipped when absent).

    CAPSTACK_SERVER=build/release/bin/capstack-server python3 tests/api/test_meshes.py [ClassName]
"""
import json
import math
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import ROOT, ServerTest  # noqa: E402

ERD = os.path.abspath(os.path.join(ROOT, "..", "shared", "models", "example-robot-data"))
CONTENT_TYPES = {"stl": "model/stl", "dae": "model/vnd.collada+xml", "obj": "model/obj"}


# The skeleton section maps the retargeting onto the robot's links (the default names the bundled
# robot's links, which these robots do not have).
SKELETON = {"ur5_robot.urdf": ("base_link", "ee_link", ["shoulder_link", "forearm_link", "wrist_3_link"]),
            "panda.urdf": ("panda_link0", "panda_hand", ["panda_link1", "panda_link4", "panda_link7"])}


def robot_scenario(urdf):
    """A scenario for a robot of example-robot-data (capsules fitted at load), in a temp file."""
    torso, head, arm = SKELETON[os.path.basename(urdf)]
    side = dict(zip(["shoulder", "elbow", "wrist"], arm))
    doc = {"format": "capstack.scenario/1", "name": os.path.basename(urdf).split(".")[0],
           "robot": {"urdf": urdf, "packages": {"example-robot-data": ERD}},
           "skeleton": {"links": {"torso": torso, "head": head, "left": side, "right": side}},
           "stack": [[{"name": "joint_limits", "type": "joint_limits"}], [{"name": "collision", "type": "collision"}]]}
    f = tempfile.NamedTemporaryFile("w", suffix=".json", delete=False)
    json.dump(doc, f)
    f.close()
    return f.name


def compose(a, b):
    """Poses [x, y, z, qx, qy, qz, qw]: a ∘ b."""
    ax, ay, az, aw = a[3:]
    bx, by, bz, bw = b[3:]
    p = rotate(a, b[:3])
    return [a[0] + p[0], a[1] + p[1], a[2] + p[2],
            aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz]


def rotate(a, v):
    qx, qy, qz, qw = a[3:]
    x, y, z = v
    cx, cy, cz = qy * z - qz * y, qz * x - qx * z, qx * y - qy * x
    return [x + 2 * (qw * cx + qy * cz - qz * cy), y + 2 * (qw * cy + qz * cx - qx * cz), z + 2 * (qw * cz + qx * cy - qy * cx)]


def link_poses(model, q):
    """Forward kinematics from the model document's "kinematics" fields only."""
    poses = {}
    out = []
    for link in model["links"]:
        k = link["kinematics"]
        if k is None:
            pose = [0, 0, 0, 0, 0, 0, 1]
        else:
            pose = compose(poses[link["parent"]], k["origin"])
            value = 0.0 if k["q"] is None else k["multiplier"] * q[k["q"]] + k["offset"]
            if k["type"] == "prismatic":
                t = rotate(pose, [c * value for c in k["axis"]])
                pose = [pose[0] + t[0], pose[1] + t[1], pose[2] + t[2]] + pose[3:]
            elif k["type"] in ("revolute", "continuous"):
                s = math.sin(value / 2)
                pose = compose(pose, [0, 0, 0] + [c * s for c in k["axis"]] + [math.cos(value / 2)])
        poses[link["name"]] = pose
        out.append(pose)
    return out


class MeshChecks:
    def model(self):
        status, ctype, body = self.server.get("/api/model")
        self.assertEqual(status, 200)
        return json.loads(body)

    def assert_unknown(self, path):
        status, ctype, body = self.server.get(path)
        self.assertEqual(status, 404, path)
        self.assertEqual(ctype, "application/json", path)
        err = json.loads(body)
        self.assertEqual(err["error"], "unknown_mesh", path)
        self.assertIn("/api/model", err["message"], path)

    def assert_refusals(self, count):
        for path in ["/api/meshes", "/api/meshes/", f"/api/meshes/{count}", "/api/meshes/99999999999", "/api/meshes/-1",
                     "/api/meshes/01", "/api/meshes/0x0", "/api/meshes/abc", "/api/meshes/0.stl", "/api/meshes/0/",
                     "/api/meshes/../../etc/passwd", "/api/meshes/..%2f..%2fCMakeLists.txt",
                     "/api/meshes/%2e%2e/%2e%2e/etc/passwd", "/api/meshes/0%00", "/api/meshes/0/../1",
                     "/api/meshes//etc/passwd", "/api/meshes/" + ERD + "/LICENSE"]:
            self.assert_unknown(path)

    def assert_kinematics(self, model):
        """FK of the streamed q from the document equals the streamed link poses."""
        status, _, body = self.server.get("/api/state")
        self.assertEqual(status, 200)
        state = json.loads(body)
        poses = link_poses(model, state["q"])
        worst = max(abs(p[k] - s[k]) for p, s in zip(poses, state["links"]) for k in range(3))
        self.assertLess(worst, 1e-6)
        return state


class MeshesBundledTest(MeshChecks, ServerTest):
    """The bundled robot: no visual elements, no mesh files; kinematics in the document."""

    def test_no_meshes_and_kinematics(self):
        import time
        time.sleep(0.2)
        model = self.model()
        self.assertTrue(all(link["visuals"] == [] and link["collision_meshes"] == [] for link in model["links"]))
        self.assertIsNone(model["links"][0]["kinematics"])
        k = model["links"][1]["kinematics"]
        self.assertTrue({"type", "origin", "axis", "q", "multiplier", "offset"} <= set(k), k)
        self.assertIn("simulated kinematic robot", model["backend"]["name"])
        self.assertGreater(model["backend"]["tracking_limit"], 0)
        state = self.assert_kinematics(model)
        self.assertIsNone(state["robot"]["tracking"])  # nothing measured
        self.assert_refusals(0)


@unittest.skipUnless(os.path.isdir(ERD), f"{ERD} is absent (../shared test data)")
class MeshesRobotsTest(MeshChecks, unittest.TestCase):
    """The UR5 (COLLADA visuals, STL collisions) and the Panda (visual meshes missing from the
    package: collision meshes served instead)."""

    def start(self, urdf):
        from test_server import Server
        scenario = robot_scenario(os.path.join(ERD, "robots", urdf))
        self.addCleanup(os.unlink, scenario)
        self.server = Server("--scenario", scenario)
        self.addCleanup(lambda: self.assertEqual(self.server.stop(), 0, "".join(self.server.log)))
        import time
        time.sleep(0.2)
        return self.model()

    def served(self, element):
        status, ctype, body = self.server.get("/" + element["url"])
        self.assertEqual(status, 200, element)
        self.assertEqual(ctype, CONTENT_TYPES[element["format"]], element)
        return body

    def test_ur5(self):
        model = self.start("ur_description/urdf/ur5_robot.urdf")
        visuals = [v for link in model["links"] for v in link["visuals"]]
        self.assertEqual(len(visuals), 7)
        by_name = {}
        for v in visuals:
            self.assertEqual(v["type"], "mesh")
            self.assertEqual(v["format"], "dae", v)
            self.assertTrue(v["uri"].startswith("package://example-robot-data/"))
            self.assertEqual(v["material"], "LightGrey")
            self.assertEqual(len(v["color"]), 4)
            self.assertEqual(len(v["origin"]), 7)
            rel = v["uri"][len("package://example-robot-data/"):]
            with open(os.path.join(ERD, rel), "rb") as f:
                self.assertEqual(self.served(v), f.read(), v["uri"])
            by_name[v["uri"]] = v["url"]
        collisions = [c for link in model["links"] for c in link["collision_meshes"]]
        self.assertEqual(len(collisions), 7)
        for c in collisions:
            self.assertEqual(c["format"], "stl")
            self.assertGreater(len(self.served(c)), 84)  # an STL header and a triangle count at least
        urls = {e["url"] for e in visuals + collisions}
        self.assertEqual(len(urls), 14, "one id per file")
        # HEAD: the headers of GET, no body.
        status, ctype, body = self.server.get("/" + visuals[0]["url"], method="HEAD")
        self.assertEqual((status, ctype, body), (200, "model/vnd.collada+xml", b""))
        self.assert_refusals(len(urls))
        self.assert_kinematics(model)

    def test_panda_without_visual_files(self):
        model = self.start("panda_description/urdf/panda.urdf")
        visuals = [v for link in model["links"] for v in link["visuals"] if v["type"] == "mesh"]
        self.assertGreaterEqual(len(visuals), 10)
        for v in visuals:  # meshes/visual/*.dae are not in the shared package
            self.assertIsNone(v["url"], v)
            self.assertEqual(v["error"], "mesh file not found", v)
        collisions = [c for link in model["links"] for c in link["collision_meshes"]]
        self.assertEqual(len(collisions), 9)  # link0..link7 and the hand; the fingers are boxes
        for c in collisions:
            self.served(c)
        self.assert_refusals(len({c["url"] for c in collisions}))
        self.assert_kinematics(model)


if __name__ == "__main__":
    unittest.main()
