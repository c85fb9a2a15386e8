#!/usr/bin/env python3
"""Writes the 32-joint test humanoid next to this script: humanoid32.urdf, capsules.json,
humanoid32.srdf and scenario.json.

The upper body is the bundled demo robot's (models/reemh: torso, head, two 7-DoF arms, the same
joints, origins and limits), standing on a pelvis with two 7-DoF legs (hip yaw/roll/pitch, knee,
ankle pitch/roll, toe). It exists to measure and test a large collision matrix (about 50
capsules, about 850 self pairs): it is not a real robot. The SRDF disables the pairs whose
capsules are within 9 cm in the zero pose (what a setup assistant marks "Adjacent") and the
shin/foot-head pairs ("Never"). Deterministic: run it
again and the files come out the same.

    python3 tests/data/humanoid32/generate.py
"""
import copy
import itertools
import json
import os
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
REEMH = os.path.join(HERE, "..", "..", "..", "models", "reemh", "reemh.urdf")

# Legs: (joint suffix, origin from the parent link, axis, lower, upper, velocity).
LEG = [
    ("1", (0.0, 0.0, 0.0), (0, 0, 1), -0.6, 0.6, 2.0),    # hip yaw
    ("2", (0.0, 0.0, 0.0), (1, 0, 0), -0.5, 0.5, 2.0),    # hip roll
    ("3", (0.0, 0.0, 0.0), (0, 1, 0), -2.0, 0.6, 2.0),    # hip pitch
    ("4", (0.0, 0.0, -0.36), (0, 1, 0), 0.0, 2.3, 2.0),   # knee
    ("5", (0.0, 0.0, -0.36), (0, 1, 0), -1.2, 0.7, 2.0),  # ankle pitch
    ("6", (0.0, 0.0, 0.0), (1, 0, 0), -0.5, 0.5, 2.0),    # ankle roll
    ("7", (0.13, 0.0, -0.06), (0, 1, 0), -0.6, 0.6, 2.0),  # toe
]
HIP_Y = 0.13  # wide enough that the thighs stand d_i apart
HIP_Z = 0.74

# Capsules: (name, link, a, b, radius). Arms and legs get "{s}" = left / right and "{y}" = +-1.
BODY = [
    ("pelvis_1", "base_link", (0.0, -0.10, 0.82), (0.0, 0.10, 0.82), 0.10),
    ("pelvis_2", "base_link", (-0.04, 0.0, 0.70), (0.04, 0.0, 0.70), 0.08),
    ("torso_1", "torso_1_link", (0.0, 0.0, 0.02), (0.0, 0.0, 0.20), 0.14),
    ("belly", "torso_1_link", (0.06, -0.06, 0.12), (0.06, 0.06, 0.12), 0.10),
    ("torso_2", "torso_2_link", (0.0, 0.0, 0.10), (0.0, 0.0, 0.28), 0.14),
    ("chest", "torso_2_link", (0.06, -0.08, 0.22), (0.06, 0.08, 0.22), 0.10),
    ("shoulder_left", "torso_2_link", (0.0, 0.10, 0.30), (0.0, 0.16, 0.30), 0.08),
    ("shoulder_right", "torso_2_link", (0.0, -0.10, 0.30), (0.0, -0.16, 0.30), 0.08),
    ("neck", "head_1_link", (0.0, 0.0, 0.0), (0.0, 0.0, 0.06), 0.05),
    ("head_1", "head_2_link", (0.02, 0.0, 0.0), (0.02, 0.0, 0.08), 0.11),
    ("face", "head_2_link", (0.08, -0.04, 0.04), (0.08, 0.04, 0.04), 0.05),
]
ARM = [
    ("arm_{s}_1", "arm_{s}_1_link", (0.0, 0.0, 0.0), (0.0, 0.04 * 1, 0.0), 0.06),
    ("arm_{s}_2", "arm_{s}_2_link", (0.0, 0.0, -0.02), (0.0, 0.0, -0.08), 0.06),
    ("arm_{s}_3", "arm_{s}_3_link", (0.0, 0.0, 0.02), (0.0, 0.0, -0.08), 0.055),
    ("arm_{s}_3b", "arm_{s}_3_link", (0.0, 0.0, -0.10), (0.0, 0.0, -0.18), 0.05),
    ("arm_{s}_4", "arm_{s}_4_link", (0.0, 0.0, 0.0), (0.0, 0.0, -0.04), 0.05),
    ("arm_{s}_5", "arm_{s}_5_link", (0.0, 0.0, 0.04), (0.0, 0.0, -0.06), 0.05),
    ("arm_{s}_5b", "arm_{s}_5_link", (0.0, 0.0, -0.08), (0.0, 0.0, -0.16), 0.045),
    ("arm_{s}_6", "arm_{s}_6_link", (0.0, 0.0, 0.0), (0.0, 0.0, -0.02), 0.04),
    ("arm_{s}_7", "arm_{s}_7_link", (0.0, 0.0, -0.03), (0.0, 0.0, -0.12), 0.045),
    ("arm_{s}_fingers", "arm_{s}_tool_link", (0.02, 0.0, 0.0), (0.02, 0.0, -0.06), 0.025),
]
LEG_CAPSULES = [
    ("leg_{s}_2", "leg_{s}_2_link", (0.0, 0.0, 0.0), (0.0, 0.0, -0.04), 0.07),
    ("leg_{s}_3", "leg_{s}_3_link", (0.0, 0.0, -0.06), (0.0, 0.0, -0.18), 0.065),
    ("leg_{s}_3b", "leg_{s}_3_link", (0.0, 0.0, -0.20), (0.0, 0.0, -0.30), 0.06),
    ("leg_{s}_4", "leg_{s}_4_link", (0.0, 0.0, -0.04), (0.0, 0.0, -0.16), 0.06),
    ("leg_{s}_4b", "leg_{s}_4_link", (0.0, 0.0, -0.18), (0.0, 0.0, -0.30), 0.05),
    ("leg_{s}_5", "leg_{s}_5_link", (0.0, 0.0, 0.0), (0.0, 0.0, -0.02), 0.045),
    ("leg_{s}_heel", "leg_{s}_6_link", (-0.04, 0.0, -0.05), (0.02, 0.0, -0.05), 0.035),
    ("leg_{s}_sole", "leg_{s}_6_link", (0.04, 0.0, -0.05), (0.10, 0.0, -0.05), 0.035),
    ("leg_{s}_toe", "leg_{s}_7_link", (0.0, 0.0, 0.0), (0.04, 0.0, 0.0), 0.03),
]

HOME = {
    "arm_left_1_joint": 0.3, "arm_left_2_joint": -0.25, "arm_left_4_joint": 1.2,
    "arm_right_1_joint": 0.3, "arm_right_2_joint": -0.25, "arm_right_4_joint": 1.2,
    "leg_left_3_joint": -0.3, "leg_left_4_joint": 0.6, "leg_left_5_joint": -0.3,
    "leg_right_3_joint": -0.3, "leg_right_4_joint": 0.6, "leg_right_5_joint": -0.3,
}


def fmt(v):
    return " ".join(repr(float(x)) if x != int(x) else str(int(x)) for x in v)


def build_urdf():
    reemh = ET.parse(REEMH).getroot()
    robot = ET.Element("robot", name="humanoid32")
    for el in reemh:
        robot.append(el)
    inertial = reemh.find("link/inertial")
    joints = []
    for side, y in (("left", 1.0), ("right", -1.0)):
        parent = "base_link"
        for k, origin, axis, lo, hi, vel in LEG:
            link = ET.SubElement(robot, "link", name=f"leg_{side}_{k}_link")
            link.append(copy.deepcopy(inertial))
            xyz = origin if k != "1" else (0.0, y * HIP_Y, HIP_Z)
            j = ET.Element("joint", name=f"leg_{side}_{k}_joint", type="revolute")
            ET.SubElement(j, "parent", link=parent)
            ET.SubElement(j, "child", link=f"leg_{side}_{k}_link")
            ET.SubElement(j, "origin", xyz=fmt(xyz), rpy="0 0 0")
            ET.SubElement(j, "axis", xyz=fmt(axis))
            ET.SubElement(j, "limit", lower=str(lo), upper=str(hi), effort="100", velocity=str(vel))
            joints.append(j)
            parent = f"leg_{side}_{k}_link"
    for j in joints:
        robot.append(j)
    return robot


def link_origins(robot):
    """World position of each link frame at q = 0 (every origin of these URDFs has rpy = 0)."""
    parent = {}
    for j in robot.findall("joint"):
        xyz = tuple(float(v) for v in j.find("origin").get("xyz").split())
        parent[j.find("child").get("link")] = (j.find("parent").get("link"), xyz)

    def pos(link):
        if link not in parent:
            return (0.0, 0.0, 0.0)
        p, xyz = parent[link]
        base = pos(p)
        return tuple(b + x for b, x in zip(base, xyz))

    return {l.get("name"): pos(l.get("name")) for l in robot.findall("link")}


def capsules():
    out = [dict(name=n, link=l, a=list(a), b=list(b), radius=r) for n, l, a, b, r in BODY]
    for group in (ARM, LEG_CAPSULES):
        for side, y in (("left", 1.0), ("right", -1.0)):
            for n, l, a, b, r in group:
                mirror = lambda p: [p[0], y * p[1], p[2]]
                out.append(dict(name=n.format(s=side), link=l.format(s=side), a=mirror(a), b=mirror(b), radius=r))
    return out


def segment_distance(p0, p1, q0, q1, steps=40):
    best = float("inf")
    for i in range(steps + 1):
        s = i / steps
        a = [p0[k] + s * (p1[k] - p0[k]) for k in range(3)]
        for j in range(steps + 1):
            t = j / steps
            b = [q0[k] + t * (q1[k] - q0[k]) for k in range(3)]
            best = min(best, sum((a[k] - b[k]) ** 2 for k in range(3)) ** 0.5)
    return best


def main():
    robot = build_urdf()
    ET.indent(robot)
    header = ("<?xml version=\"1.0\"?>\n<!-- Generated by tests/data/humanoid32/generate.py: the demo robot's upper body on two "
              "7-DoF legs, 32 movable joints. A test/benchmark model, not a real robot. -->\n")
    with open(os.path.join(HERE, "humanoid32.urdf"), "w") as f:
        f.write(header + ET.tostring(robot, encoding="unicode") + "\n")

    caps = capsules()
    with open(os.path.join(HERE, "capsules.json"), "w") as f:
        doc = {"format": "capstack.capsules/1",
               "comment": "Generated by generate.py: 49 capsules for the 32-joint test humanoid. Points a, b in the link frame [m].",
               "capsules": caps}
        f.write(json.dumps(doc, indent=1) + "\n")

    origin = link_origins(robot)
    world = lambda c, p: [o + x for o, x in zip(origin[c["link"]], c[p])]
    disabled = set()
    for c1, c2 in itertools.combinations(caps, 2):
        if c1["link"] == c2["link"]:
            continue
        d = segment_distance(world(c1, "a"), world(c1, "b"), world(c2, "a"), world(c2, "b")) - c1["radius"] - c2["radius"]
        if d < 0.09:
            disabled.add(tuple(sorted((c1["link"], c2["link"]))))
    # The base is fixed: shins and feet cannot reach the head ("Never").
    never = set()
    for side in ("left", "right"):
        for k in ("4", "5", "6", "7"):
            for upper in ("head_1_link", "head_2_link"):
                never.add(tuple(sorted((f"leg_{side}_{k}_link", upper))))
    with open(os.path.join(HERE, "humanoid32.srdf"), "w") as f:
        f.write("<?xml version=\"1.0\"?>\n<!-- Generated by generate.py: link pairs whose capsules are within 9 cm in the zero pose, and shin/foot-head pairs. -->\n")
        f.write("<robot name=\"humanoid32\">\n")
        for l1, l2 in sorted(disabled):
            f.write(f"  <disable_collisions link1=\"{l1}\" link2=\"{l2}\" reason=\"Adjacent\"/>\n")
        for l1, l2 in sorted(never - disabled):
            f.write(f"  <disable_collisions link1=\"{l1}\" link2=\"{l2}\" reason=\"Never\"/>\n")
        f.write("</robot>\n")

    scenario = {
        "format": "capstack.scenario/1",
        "name": "humanoid32",
        "robot": {"urdf": "humanoid32.urdf", "capsules": "capsules.json", "srdf": "humanoid32.srdf"},
        "collision": {"self": {"d_s": 0.03, "d_i": 0.12, "epsilon": 0.5},
                      "objects": {"d_s": 0.10, "d_i": 0.25, "epsilon": 1.0}, "object_capacity": 8},
        "home": HOME,
        "stack": [
            [{"name": "joint_limits", "type": "joint_limits", "gain": 1}],
            [{"name": "collision", "type": "collision"}],
            [{"name": "left_wrist", "type": "position", "link": "arm_left_tool_link", "gain": 10, "damping": 0.05}],
            [{"name": "right_wrist", "type": "position", "link": "arm_right_tool_link", "gain": 10, "damping": 0.05}],
            [{"name": "posture", "type": "posture", "gain": 1, "reference": "home"}],
        ],
    }
    with open(os.path.join(HERE, "scenario.json"), "w") as f:
        f.write(json.dumps(scenario, indent=1) + "\n")


if __name__ == "__main__":
    main()
