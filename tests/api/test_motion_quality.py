#!/usr/bin/env python3
"""Motion-quality API tests: drive the real server into its collision constraints and check every
streamed state frame (the server streams at the control rate, --stream-rate 500), computing
everything from the frames' own numbers and the model files, independently of the server's
distances:

  (a) margin: min over frames and existing pairs of d - d_s >= -MARGIN_TOLERANCE, with d our own
      segment-segment / segment-box / point-segment distance minus the radii, from the streamed
      capsules (and, as a second figure, from capsules placed by our own FK of the streamed q);
  (b) one instant: our pure-Python FK (models/reemh/reemh.urdf) of the streamed q equals the
      streamed links (and capsules) of the same frame;
  (c) motion quality from frames exactly one tick apart: |Δq̇|/Δt <= a_max per joint, no chatter
      ticks (a joint's q̇ changes sign with |q̇| > CHATTER_SPEED on both sides); for the torso hold
      also the hands (the tool links, from the streamed links) at rest in the hold's last second:
      below SETTLE_HAND_SPEED (the joints' largest |q̇| there is printed, not asserted:
      docs/tasks.md, "At rest").

Every case prints a one-line summary (grep "motion-quality:") before it asserts.

    CAPSTACK_SERVER=build/release/bin/capstack-server /usr/bin/python3 tests/api/test_motion_quality.py [ClassName]

Classes: MotionGeometryTest (no server: the geometry and FK code against hand-computed cases),
MotionTorsoHoldTest, MotionBoxDriveTest, MotionBoxNormalDriveTest, MotionSphereDriveTest,
MotionCapsuleDriveTest.
"""
import asyncio
import json
import math
import os
import random
import sys
import unittest
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import SCENARIO, Client, ServerTest  # noqa: E402
from test_state_frames import rotate  # noqa: E402

# ------------------------------------------------------------------------------------------------
# Thresholds (named so they can be adjusted after measuring).

STREAM_RATE = 500              # --stream-rate: one state frame per control tick
MARGIN_TOLERANCE = 1e-3        # m: d - d_s >= -1 mm
FK_POSITION_TOLERANCE = 1e-6   # m: FK(q) vs streamed link positions / capsule endpoints
FK_ORIENTATION_TOLERANCE = 1e-6  # largest quaternion component difference (sign-aligned)
ACCELERATION_SLACK = 1e-9      # rad/s^2, on top of the state frames' 9-significant-digit rounding
CHATTER_SPEED = 0.5            # rad/s: a sign change of q̇ above this on both sides is a chatter tick
HOLD_SECONDS = 5.0             # torso hold duration
SETTLE_AFTER = HOLD_SECONDS - 1.0  # s after the torso-hold targets are applied (the last second) ...
SETTLE_HAND_SPEED = 0.01       # ... the tool links move slower than this [m/s]
HANDS = ("arm_left_tool_link", "arm_right_tool_link")
DRIVE_SECONDS = 4.0            # obstacle drive duration
PRE_ROLL_SECONDS = 0.3         # frames at rest recorded before the targets are set
HEARTBEAT_PERIOD = 0.05        # s
LEASE_TIMEOUT = 1.0            # s (--lease-timeout)

TORSO_TARGETS = {"left_wrist": [0.0, -0.1, 1.23], "right_wrist": [0.0, 0.1, 1.23]}
BOX_CENTRE = [0.7637, 0.3583, 1.0895]
BOX_ORIENTATION = [0.0, 0.0, math.sin(math.pi / 8), math.cos(math.pi / 8)]  # 45° about z
BOX_SIZE = [0.1, 0.3, 0.3]
BEHIND = 0.2                   # m: the wrist target is this far behind the obstacle centre along +x (world)
FEED_SPEED = 1.0               # m/s: the target's feed-forward velocity, along the same direction

# ------------------------------------------------------------------------------------------------
# Vectors and quaternions [x, y, z, w].


def sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def add(a, b):
    return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]


def scale(a, s):
    return [a[0] * s, a[1] * s, a[2] * s]


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a):
    return math.sqrt(dot(a, a))


def lerp(a, b, t):
    return [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]


def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return [aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz]


def qconj(q):
    return [-q[0], -q[1], -q[2], q[3]]


def qaxis(axis, angle):
    n = norm(axis)
    s = math.sin(0.5 * angle) / n
    return [axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle)]


def qrpy(r, p, y):
    """URDF rpy: R = Rz(y) Ry(p) Rx(r)."""
    return qmul(qaxis([0, 0, 1], y), qmul(qaxis([0, 1, 0], p), qaxis([1, 0, 0], r)))


def quat_difference(a, b):
    """Largest component difference of two unit quaternions, sign-aligned (q and -q are one rotation)."""
    s = 1.0 if sum(x * y for x, y in zip(a, b)) >= 0 else -1.0
    return max(abs(x - s * y) for x, y in zip(a, b))


# ------------------------------------------------------------------------------------------------
# Distances (our own; signed where the shapes overlap, like the server's).


def point_segment_distance(p, a, b):
    ab = sub(b, a)
    L2 = dot(ab, ab)
    t = 0.0 if L2 == 0.0 else min(1.0, max(0.0, dot(sub(p, a), ab) / L2))
    return norm(sub(p, lerp(a, b, t)))


def segment_segment_distance(p0, p1, q0, q1):
    """Closest distance between segments [p0, p1] and [q0, q1] (Ericson, Real-Time Collision
    Detection 5.1.9, with the degenerate and parallel cases handled)."""
    d1, d2, r = sub(p1, p0), sub(q1, q0), sub(p0, q0)
    a, e, f = dot(d1, d1), dot(d2, d2), dot(d2, r)
    eps = 1e-18
    if a <= eps and e <= eps:
        return norm(r)
    if a <= eps:
        s, t = 0.0, min(1.0, max(0.0, f / e))
    else:
        c = dot(d1, r)
        if e <= eps:
            s, t = min(1.0, max(0.0, -c / a)), 0.0
        else:
            b = dot(d1, d2)
            denom = a * e - b * b
            s = min(1.0, max(0.0, (b * f - c * e) / denom)) if denom > 1e-14 * a * e else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t, s = 0.0, min(1.0, max(0.0, -c / a))
            elif t > 1.0:
                t, s = 1.0, min(1.0, max(0.0, (b - c) / a))
    d = norm(sub(lerp(p0, p1, s), lerp(q0, q1, t)))
    # Parallel segments: the s = 0 choice above is exact only at the clamp; check the four
    # endpoint-to-segment distances too (one of them is the minimum for parallel segments).
    return min(d, point_segment_distance(p0, q0, q1), point_segment_distance(p1, q0, q1),
               point_segment_distance(q0, p0, p1), point_segment_distance(q1, p0, p1))


def point_box_signed_distance(p, centre, orientation, half):
    """Exact signed distance of p to the oriented box (negative inside: minus the depth)."""
    l = rotate(qconj(orientation), sub(p, centre))
    q = [abs(l[0]) - half[0], abs(l[1]) - half[1], abs(l[2]) - half[2]]
    outside = math.sqrt(sum(max(c, 0.0) ** 2 for c in q))
    inside = min(max(q), 0.0)
    return outside + inside


def golden_min(f, lo=0.0, hi=1.0, tol=1e-12):
    """Minimum of a convex f on [lo, hi] by golden-section search (endpoints included)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    while b - a > tol:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return min(fc, fd, f(lo), f(hi), f(0.5 * (a + b)))


def segment_box_signed_distance(a, b, centre, orientation, half):
    """Signed distance of the segment [a, b] to the oriented box: the signed distance to a convex
    set is convex, so it is convex along the segment and golden-section search finds its minimum."""
    return golden_min(lambda t: point_box_signed_distance(lerp(a, b, t), centre, orientation, half))


def capsule_object_distance(seg, obj):
    """Distance of a robot capsule [x0 y0 z0 x1 y1 z1 r] to an object (shape, position, orientation)."""
    a, b, r = seg[0:3], seg[3:6], seg[6]
    shape, pos, ori = obj["shape"], obj["position"], obj.get("orientation", [0, 0, 0, 1])
    if shape["type"] == "sphere":
        return point_segment_distance(pos, a, b) - r - shape["radius"]
    if shape["type"] == "capsule":
        h = rotate(ori, [0.0, 0.0, 0.5 * shape["length"]])
        return segment_segment_distance(a, b, sub(pos, h), add(pos, h)) - r - shape["radius"]
    if shape["type"] == "box":
        return segment_box_signed_distance(a, b, pos, ori, [0.5 * s for s in shape["size"]]) - r
    raise ValueError(f"unknown shape {shape}")


# ------------------------------------------------------------------------------------------------
# Forward kinematics from the URDF.


def floats(text, default):
    return [float(x) for x in text.split()] if text is not None else list(default)


class Urdf:
    """The joint tree of a URDF: per child link its joint (type, origin, axis, parent)."""

    def __init__(self, path):
        root = ET.parse(path).getroot()
        self.links = [l.get("name") for l in root.findall("link")]
        self.joints = {}  # child link -> joint
        for j in root.findall("joint"):
            origin = j.find("origin")
            axis = j.find("axis")
            kind = j.get("type")
            if kind not in ("revolute", "continuous", "prismatic", "fixed"):
                raise ValueError(f"joint {j.get('name')}: type {kind} not supported")
            if j.find("mimic") is not None:
                raise ValueError(f"joint {j.get('name')}: mimic joints not supported")
            xyz = floats(origin.get("xyz") if origin is not None else None, [0, 0, 0])
            rpy = floats(origin.get("rpy") if origin is not None else None, [0, 0, 0])
            self.joints[j.find("child").get("link")] = {
                "name": j.get("name"), "type": kind, "parent": j.find("parent").get("link"),
                "xyz": xyz, "quat": qrpy(*rpy),
                "axis": floats(axis.get("xyz") if axis is not None else None, [1, 0, 0])}
        roots = [l for l in self.links if l not in self.joints]
        if len(roots) != 1:
            raise ValueError(f"URDF has {len(roots)} root links")
        self.root = roots[0]
        # Parents before children.
        self.order, queue = [self.root], [self.root]
        while queue:
            p = queue.pop(0)
            for child, j in self.joints.items():
                if j["parent"] == p:
                    self.order.append(child)
                    queue.append(child)

    def fk(self, q_by_joint):
        """World pose (position, quaternion) of every link; the root is the world frame."""
        poses = {self.root: ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])}
        for link in self.order[1:]:
            j = self.joints[link]
            pp, pq = poses[j["parent"]]
            p = add(pp, rotate(pq, j["xyz"]))
            o = qmul(pq, j["quat"])
            if j["type"] in ("revolute", "continuous"):
                o = qmul(o, qaxis(j["axis"], q_by_joint[j["name"]]))
            elif j["type"] == "prismatic":
                n = norm(j["axis"])
                p = add(p, rotate(o, scale(j["axis"], q_by_joint[j["name"]] / n)))
            poses[link] = (p, o)
        return poses


def scenario_urdf():
    with open(SCENARIO) as f:
        scenario = json.load(f)
    return os.path.join(os.path.dirname(SCENARIO), scenario["robot"]["urdf"])


def joint_acceleration_limits(model):
    """Per-joint acceleration limits a_max from the model document (joints[i]["acceleration"])."""
    return [float(j["acceleration"]) for j in model["joints"]]


def rounding9(v):
    """Largest error of v printed with 9 significant digits (the state frames' number format)."""
    if v == 0.0 or not math.isfinite(v):
        return 0.0
    return 0.5 * 10.0 ** (math.floor(math.log10(abs(v))) - 8)


# ------------------------------------------------------------------------------------------------
# Frame analysis.


class Analysis:
    def __init__(self, model, objects, urdf):
        """objects: slot -> {"name", "shape", "position", "orientation"} as this test set them."""
        self.model = model
        self.objects = objects
        self.urdf = urdf
        self.joint_names = [j["name"] for j in model["joints"]]
        self.link_names = [l["name"] for l in model["links"]]
        self.capsule_index = {c["name"]: i for i, c in enumerate(model["capsules"])}
        self.a_max = joint_acceleration_limits(model)
        self.rate = float(model["rate"])
        # The pairs that exist (the model document lists only the pairs the SRDF and the
        # adjacency rules leave) and are enabled; object pairs only for the slots we filled.
        self.pairs = []
        for p in model["pairs"]:
            if not p["enabled"]:
                continue
            if p["b"] is None and p["object_slot"] not in objects:
                continue
            self.pairs.append(p)
        self.d_s = {p["name"]: p["d_s"] for p in self.pairs}

    def margins(self, capsules):
        """(d - d_s, pair name) of every pair, d from our own geometry."""
        out = []
        for p in self.pairs:
            A = capsules[self.capsule_index[p["a"]]]
            if p["b"] is not None:
                B = capsules[self.capsule_index[p["b"]]]
                d = segment_segment_distance(A[0:3], A[3:6], B[0:3], B[3:6]) - A[6] - B[6]
            else:
                d = capsule_object_distance(A, self.objects[p["object_slot"]])
            out.append((d - p["d_s"], p["name"]))
        return out

    def fk_capsules(self, poses):
        caps = []
        for c in self.model["capsules"]:
            p, o = poses[c["link"]]
            caps.append(add(p, rotate(o, c["a"])) + add(p, rotate(o, c["b"])) + [c["radius"]])
        return caps

    def run(self, frames, start=None, settle_from=None):
        r = {"start": start, "frames": len(frames), "pairs": len(self.pairs), "margin": (math.inf, None, None),
             "fk_margin": (math.inf, None, None), "fk_pos": (0.0, None, None), "fk_rot": (0.0, None, None),
             "cap_pos": (0.0, None, None), "qdd": (0.0, None, None, 0.0), "qdd_over": [],
             "chatter": 0, "steps": 0, "gaps": 0, "skipped_ticks": 0, "settle": (0.0, None, None),
             "settle_frames": 0, "held": 0, "status": {}, "fk_lag1": 0.0, "vs_server": 0.0,
             "watchdog": 0, "held_steps": 0, "integration": 0.0, "hand_speed": (0.0, None, None)}
        prev, prev_poses = None, None
        for s in frames:
            t = s["time"]
            r["held"] += 1 if s["held"] else 0
            r["watchdog"] += 1 if (s["watchdog"] or s["estop"]) else 0
            r["status"][s["status"]] = r["status"].get(s["status"], 0) + 1
            # (a) margins from the streamed capsules, and from capsules placed by our FK of q.
            streamed = self.margins(s["capsules"])
            m = min(streamed, default=(math.inf, None))
            if m[0] < r["margin"][0]:
                r["margin"] = (m[0], m[1], t)
            q_by = dict(zip(self.joint_names, s["q"]))
            poses = self.urdf.fk(q_by)
            fkc = self.fk_capsules(poses)
            m = min(self.margins(fkc), default=(math.inf, None))
            if m[0] < r["fk_margin"][0]:
                r["fk_margin"] = (m[0], m[1], t)
            # (b) one instant: FK(q) = links, and the capsules sit on those links.
            for name, pose in zip(self.link_names, s["links"]):
                p, o = poses[name]
                e = norm(sub(p, pose[0:3]))
                if e > r["fk_pos"][0]:
                    r["fk_pos"] = (e, name, t)
                e = quat_difference(o, pose[3:7])
                if e > r["fk_rot"][0]:
                    r["fk_rot"] = (e, name, t)
            # Diagnostic only: our distances against the server's own for the pairs it evaluated.
            ours = {name: m + self.d_s[name] for m, name in streamed}
            for p in s["pairs"]:
                if p["name"] in ours:
                    r["vs_server"] = max(r["vs_server"], abs(ours[p["name"]] - p["d"]))
            # Diagnostic only: how far the links are from FK of the previous tick's q.
            if prev is not None and s["tick"] - prev["tick"] == 1:
                e = max((norm(sub(prev_poses[name][0], pose[0:3])) for name, pose in zip(self.link_names, s["links"])),
                        default=0.0)
                r["fk_lag1"] = max(r["fk_lag1"], e)
            for c, mine, got in zip(self.model["capsules"], fkc, s["capsules"]):
                e = max(norm(sub(mine[0:3], got[0:3])), norm(sub(mine[3:6], got[3:6])))
                if e > r["cap_pos"][0]:
                    r["cap_pos"] = (e, c["name"], t)
            # (c) accelerations and chatter between frames exactly one tick apart.
            if prev is not None:
                dticks = s["tick"] - prev["tick"]
                if dticks == 1 and s["held"]:
                    r["held_steps"] += 1  # a hold stops the robot at once: not acceleration-limited
                elif dticks == 1:
                    r["steps"] += 1
                    dt = 1.0 / self.rate
                    # Diagnostic only (docs/protocol.md, one instant): next q = q + qdot * period.
                    r["integration"] = max(r["integration"], max(abs(q1 - (q0 + v0 * dt)) for q0, v0, q1 in
                                                                 zip(prev["q"], prev["qdot"], s["q"])))
                    chatter = False
                    for j, (v0, v1) in enumerate(zip(prev["qdot"], s["qdot"])):
                        acc = abs(v1 - v0) / dt
                        if acc > r["qdd"][0]:
                            r["qdd"] = (acc, self.joint_names[j], t, self.a_max[j])
                        allowed = self.a_max[j] + ACCELERATION_SLACK + (rounding9(v0) + rounding9(v1)) / dt
                        if acc > allowed:
                            r["qdd_over"].append((t, self.joint_names[j], acc))
                        if v0 * v1 < 0 and abs(v0) > CHATTER_SPEED and abs(v1) > CHATTER_SPEED:
                            chatter = True
                    r["chatter"] += 1 if chatter else 0
                elif dticks > 1:
                    r["gaps"] += 1
                    r["skipped_ticks"] += dticks - 1
            if settle_from is not None and t >= settle_from - 0.5 / self.rate:
                r["settle_frames"] += 1
                j = max(range(len(s["qdot"])), key=lambda k: abs(s["qdot"][k]))
                if abs(s["qdot"][j]) > r["settle"][0]:
                    r["settle"] = (abs(s["qdot"][j]), self.joint_names[j], t)
                if prev is not None and s["tick"] - prev["tick"] == 1:
                    for hand in HANDS:
                        k = self.link_names.index(hand)
                        v = norm(sub(s["links"][k][0:3], prev["links"][k][0:3])) * self.rate
                        if v > r["hand_speed"][0]:
                            r["hand_speed"] = (v, hand, t)
            prev, prev_poses = s, poses
        return r


def summary(case, r):
    m, fm = r["margin"], r["fk_margin"]
    a = r["qdd"]
    pct = 100.0 * r["chatter"] / r["steps"] if r["steps"] else 0.0
    text = (f"motion-quality: {case}: {r['frames']} frames checked ({r['steps']} one-tick steps, {r['gaps']} gaps, "
            f"{r['skipped_ticks']} ticks skipped; targets applied at t={r['start']}), {r['pairs']} pairs; "
            f"min d-d_s {m[0] * 1e3:+.2f} mm on {m[1]} at t={m[2]:.3f} s "
            f"(FK(q) capsules: {fm[0] * 1e3:+.2f} mm on {fm[1]}); "
            f"max |qdd| {a[0]:.1f} rad/s^2 on {a[1]} at t={a[2]} (limit {a[3]:g}), {len(r['qdd_over'])} over; "
            f"chatter {r['chatter']}/{r['steps']} ticks ({pct:.0f} %); "
            f"FK mismatch {r['fk_pos'][0]:.2e} m on {r['fk_pos'][1]}, quat {r['fk_rot'][0]:.2e}, "
            f"capsules {r['cap_pos'][0]:.2e} m (links vs FK of the previous tick's q: {r['fk_lag1']:.2e} m); "
            f"max |q' - (q + qdot dt)| {r['integration']:.1e} rad")
    if r["settle_frames"]:
        text += (f"; in the last second: max |qdot| {r['settle'][0]:.2e} rad/s on {r['settle'][1]}, hands at most "
                 f"{r['hand_speed'][0] * 1e3:.2f} mm/s")
    text += f"; held {r['held']} (watchdog/estop {r['watchdog']}), status {r['status']}; our d vs the server's d: max {r['vs_server']:.1e} m"
    return text


# ------------------------------------------------------------------------------------------------
# The server-driven cases.


class Recorder(Client):
    """A client that keeps every state frame it receives (parsed)."""

    def __init__(self, ws):
        super().__init__(ws)
        self.log = []

    def on_state(self, m):
        super().on_state(m)
        self.log.append(m)


class MotionCase(ServerTest):
    # A longer lease than the default 0.2 s: a heartbeat delayed on a loaded machine must not
    # make the robot hold (qdot = 0 at once) in the middle of a measurement.
    args = ("--stream-rate", str(STREAM_RATE), "--lease-timeout", str(LEASE_TIMEOUT))

    def model(self):
        status, _, raw = self.server.get("/api/model")
        self.assertEqual(status, 200)
        return json.loads(raw)

    async def heartbeats(self, c):
        while True:
            await c.send({"type": "heartbeat"})
            await asyncio.sleep(HEARTBEAT_PERIOD)

    async def drive(self, targets, seconds, objects=()):
        """Take the operator role, set `objects`, record PRE_ROLL_SECONDS at rest, set `targets`
        and record for `seconds`. Returns (frames, control time of the first frame with the
        targets, slot -> object)."""
        c = await Recorder.connect(self.server)
        a = await c.call({"type": "subscribe", "id": "sub", "state": True, "events": False, "rate": STREAM_RATE})
        self.assertEqual(a["type"], "ack", a)
        self.assertEqual(a["rate"], STREAM_RATE)
        a = await c.call({"type": "take_operator", "id": "op"})
        self.assertEqual(a["type"], "ack", a)
        beat = asyncio.ensure_future(self.heartbeats(c))
        slots = {}
        try:
            for i, o in enumerate(objects):
                a = await c.call({"type": "set_object", "id": f"obj{i}", **o})
                self.assertEqual(a["type"], "ack", a)
                slots[a["slot"]] = o
            await asyncio.sleep(PRE_ROLL_SECONDS)
            n0 = len(c.log)
            a = await c.call({"type": "set_targets", "id": "targets", "targets": targets})
            self.assertEqual(a["type"], "ack", a)
            await asyncio.sleep(seconds)
            n1 = len(c.log)
        finally:
            beat.cancel()
            try:
                await beat
            except asyncio.CancelledError:
                pass
        await c.close()
        frames = c.log[n0:n1]
        self.assertGreater(len(frames), 0.5 * STREAM_RATE * seconds, "too few state frames")
        start = None
        for s in frames:
            if all(s["targets"][k].get("position") is not None and
                   max(abs(a - b) for a, b in zip(s["targets"][k]["position"], v["position"])) < 1e-8
                   for k, v in targets.items()):
                start = s["time"]
                break
        self.assertIsNotNone(start, "the targets never showed in the state frames")
        return frames, start, slots

    def check(self, case, frames, start, slots, settle_from=None):
        model = self.model()
        self.assertEqual(model["rate"], STREAM_RATE, "the test assumes a 500 Hz control loop")
        self.assertEqual(len(model["links"]), len(frames[0]["links"]))
        # The objects in the frames are the ones we set (we use our own copy for distances).
        for slot, o in slots.items():
            got = [x for x in frames[-1]["objects"] if x["slot"] == slot]
            self.assertEqual(len(got), 1, (slot, frames[-1]["objects"]))
            for u, v in zip(got[0]["position"], o["position"]):
                self.assertAlmostEqual(u, v, places=6)
        an = Analysis(model, slots, Urdf(scenario_urdf()))
        r = an.run(frames, start, settle_from)
        print("\n" + summary(case, r), flush=True)
        failures = []
        if r["margin"][0] < -MARGIN_TOLERANCE:
            failures.append(f"margin {r['margin'][0] * 1e3:.2f} mm < -{MARGIN_TOLERANCE * 1e3:g} mm on {r['margin'][1]} "
                            f"at t={r['margin'][2]:.3f} s (streamed capsules)")
        if r["fk_margin"][0] < -MARGIN_TOLERANCE:
            failures.append(f"margin {r['fk_margin'][0] * 1e3:.2f} mm < -{MARGIN_TOLERANCE * 1e3:g} mm on "
                            f"{r['fk_margin'][1]} (capsules from FK of the streamed q)")
        if r["fk_pos"][0] > FK_POSITION_TOLERANCE or r["fk_rot"][0] > FK_ORIENTATION_TOLERANCE:
            failures.append(f"FK(q) != links: {r['fk_pos'][0]:.2e} m on {r['fk_pos'][1]}, quaternion "
                            f"{r['fk_rot'][0]:.2e} on {r['fk_rot'][1]}")
        if r["cap_pos"][0] > FK_POSITION_TOLERANCE:
            failures.append(f"FK(q) capsules != streamed capsules: {r['cap_pos'][0]:.2e} m on {r['cap_pos'][1]}")
        if r["qdd_over"]:
            failures.append(f"|qdd| above a_max on {len(r['qdd_over'])} joint-ticks, "
                            f"largest {r['qdd'][0]:.1f} rad/s^2 on {r['qdd'][1]}")
        if r["chatter"]:
            failures.append(f"{r['chatter']} chatter ticks of {r['steps']}")
        if settle_from is not None and r["hand_speed"][0] >= SETTLE_HAND_SPEED:
            failures.append(f"hands not at rest {SETTLE_AFTER:g} s into the hold: {r['hand_speed'][1]} at "
                            f"{r['hand_speed'][0] * 1e3:.2f} mm/s at t={r['hand_speed'][2]:.3f} s")
        if r["watchdog"]:
            failures.append(f"{r['watchdog']} frames under watchdog/estop: the lease lapsed, the run is not valid")
        if r["held"]:
            failures.append(f"{r['held']} frames held (qdot forced to zero: watchdog, estop or a failed solve)")
        if r["steps"] < 0.5 * len(frames):
            failures.append(f"only {r['steps']} one-tick steps in {len(frames)} frames")
        if failures:
            self.fail(f"{case}:\n  " + "\n  ".join(failures))


class MotionTorsoHoldTest(MotionCase):
    def test_hold_inside_torso(self):
        targets = {k: {"position": v} for k, v in TORSO_TARGETS.items()}
        result = {}

        async def body():
            result["frames"], result["start"], result["slots"] = await self.drive(targets, HOLD_SECONDS)
        self.run_async(body())
        self.check("TorsoHold", result["frames"], result["start"], result["slots"], settle_from=result["start"] + SETTLE_AFTER)
        # The server's own count of chatter ticks (every tick, not only the streamed ones) agrees.
        status, _, raw = self.server.get("/metrics")
        self.assertEqual(status, 200)
        chatter = [line for line in raw.decode().splitlines() if line.startswith("capstack_chatter_ticks_total ")]
        self.assertEqual(len(chatter), 1, "capstack_chatter_ticks_total in /metrics")
        self.assertEqual(float(chatter[0].split()[1]), 0.0)


class ObstacleDrive(MotionCase):
    """Drive the left wrist through an obstacle: target BEHIND m beyond its centre along
    `direction` (world), feed-forward velocity FEED_SPEED along it, for DRIVE_SECONDS."""
    shape = None
    case = None
    direction = [1.0, 0.0, 0.0]

    def test_drive_through(self):
        if self.shape is None:
            self.skipTest("base class")
        obstacle = {"name": "obstacle", "position": BOX_CENTRE, "orientation": BOX_ORIENTATION,
                    "velocity": [0, 0, 0], "shape": self.shape}
        targets = {"left_wrist": {"position": add(BOX_CENTRE, scale(self.direction, BEHIND)),
                                  "velocity": scale(self.direction, FEED_SPEED)}}
        result = {}

        async def body():
            result["frames"], result["start"], result["slots"] = await self.drive(targets, DRIVE_SECONDS, [obstacle])
        self.run_async(body())
        self.check(self.case, result["frames"], result["start"], result["slots"])


class MotionBoxDriveTest(ObstacleDrive):
    shape = {"type": "box", "size": BOX_SIZE}
    case = "BoxDrive"


class MotionBoxNormalDriveTest(ObstacleDrive):
    """As BoxDrive, but behind the box along its own x axis (the normal of its large faces)."""
    shape = {"type": "box", "size": BOX_SIZE}
    case = "BoxNormalDrive"
    direction = rotate(BOX_ORIENTATION, [1.0, 0.0, 0.0])


class MotionSphereDriveTest(ObstacleDrive):
    shape = {"type": "sphere", "radius": 0.12}
    case = "SphereDrive"


class MotionCapsuleDriveTest(ObstacleDrive):
    shape = {"type": "capsule", "radius": 0.08, "length": 0.25}  # along the obstacle's z
    case = "CapsuleDrive"


del ObstacleDrive  # not a test class of its own (unittest would collect it)

# ------------------------------------------------------------------------------------------------
# Self-checks of the geometry and FK (no server).


def brute_segment_segment(p0, p1, q0, q1):
    # min over s of (min over t of |p(s) - q(t)|): jointly convex, so nested searches are exact.
    return golden_min(lambda s: golden_min(lambda t: norm(sub(lerp(p0, p1, s), lerp(q0, q1, t))), tol=1e-10), tol=1e-10)


class MotionGeometryTest(unittest.TestCase):
    def test_segment_segment(self):
        d = segment_segment_distance
        self.assertAlmostEqual(d([0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]), 1.0, places=12)       # parallel
        self.assertAlmostEqual(d([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0]), math.sqrt(2), places=12)  # parallel, apart
        self.assertAlmostEqual(d([-1, 0, 0], [1, 0, 0], [0, -1, 2], [0, 1, 2]), 2.0, places=12)    # skew, crossing
        self.assertAlmostEqual(d([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 5, 0]), math.sqrt(2), places=12)  # end to end
        self.assertAlmostEqual(d([0, 0, 0], [2, 0, 0], [1, 0, 0], [3, 0, 0]), 0.0, places=12)      # collinear overlap
        self.assertAlmostEqual(d([0, 0, 0], [0, 0, 0], [1, 1, 1], [1, 1, 1]), math.sqrt(3), places=12)  # two points
        self.assertAlmostEqual(d([0, 0, 0], [0, 0, 0], [-1, 1, 0], [1, 1, 0]), 1.0, places=12)     # point to segment
        self.assertAlmostEqual(d([0, 0, 0], [0, 0, 4], [1, 0, 2], [5, 0, 3]), 1.0, places=12)      # end to interior
        rng = random.Random(7)
        for _ in range(200):
            pts = [[rng.uniform(-1, 1) for _ in range(3)] for _ in range(4)]
            if rng.random() < 0.2:  # near-parallel
                pts[3] = add(pts[2], add(sub(pts[1], pts[0]), [rng.uniform(-1e-9, 1e-9) for _ in range(3)]))
            self.assertAlmostEqual(d(*pts), brute_segment_segment(*pts), places=8, msg=pts)

    def test_segment_box(self):
        unit = [0, 0, 0, 1]
        h = [1, 1, 1]
        f = segment_box_signed_distance
        self.assertAlmostEqual(f([3, 0, 0], [3, 5, 0], [0, 0, 0], unit, h), 2.0, places=9)          # face
        self.assertAlmostEqual(f([2, 2, 0], [3, 3, 0], [0, 0, 0], unit, h), math.sqrt(2), places=9)  # edge
        self.assertAlmostEqual(f([2, 2, 2], [3, 3, 9], [0, 0, 0], unit, h), math.sqrt(3), places=9)  # corner
        self.assertAlmostEqual(f([-3, 0, 0], [3, 0, 0], [0, 0, 0], unit, h), -1.0, places=9)        # through the centre
        self.assertAlmostEqual(f([-3, 0.5, 0], [3, 0.5, 0], [0, 0, 0], unit, h), -0.5, places=9)    # through, off centre
        self.assertAlmostEqual(f([1.5, -4, 0], [1.5, 4, 0], [0, 0, 0], unit, h), 0.5, places=9)     # passing by a face
        # 45° about z: the vertical edge at x = sqrt(2) faces a segment at x = 3.
        q45 = [0, 0, math.sin(math.pi / 8), math.cos(math.pi / 8)]
        self.assertAlmostEqual(f([3, 0, -5], [3, 0, 5], [0, 0, 0], q45, h), 3 - math.sqrt(2), places=9)
        # Centred at (1, 2, 3): in xy the box is the diamond |x| + |y| <= sqrt(2) around (1, 2); the
        # segment's (3, 0) is (2, -2) from it, 2 sqrt(2) - 1 from the diamond's edge.
        self.assertAlmostEqual(f([3, 0, -5], [3, 0, 5], [1, 2, 3], q45, h), 2 * math.sqrt(2) - 1, places=9)
        # The bundled box: [0.1, 0.3, 0.3] at BOX_CENTRE, 45° about z. Its face normals in the
        # xy-plane are (c, s) and (-s, c) with c = s = sqrt(1/2); a point 0.25 m out along the
        # first normal is 0.2 m from the 0.05 m face.
        n = [math.sqrt(0.5), math.sqrt(0.5), 0]
        p = add(BOX_CENTRE, scale(n, 0.25))
        hb = [0.05, 0.15, 0.15]
        self.assertAlmostEqual(point_box_signed_distance(p, BOX_CENTRE, BOX_ORIENTATION, hb), 0.2, places=12)
        self.assertAlmostEqual(f(add(p, [0, 0, -0.1]), add(p, [0, 0, 0.1]), BOX_CENTRE, BOX_ORIENTATION, hb), 0.2, places=9)
        # The wrist driven along +x through its centre: deepest at the centre, 0.05 m inside.
        self.assertAlmostEqual(f(sub(BOX_CENTRE, [0.3, 0, 0]), add(BOX_CENTRE, [0.3, 0, 0]), BOX_CENTRE, BOX_ORIENTATION, hb),
                               -0.05, places=9)
        # Against a dense sampling of the exact point distance.
        rng = random.Random(3)
        for _ in range(50):
            a = [rng.uniform(-2, 2) for _ in range(3)]
            b = [rng.uniform(-2, 2) for _ in range(3)]
            sampled = min(point_box_signed_distance(lerp(a, b, i / 20000), [0, 0, 0], q45, [0.5, 0.2, 0.3]) for i in range(20001))
            got = f(a, b, [0, 0, 0], q45, [0.5, 0.2, 0.3])
            self.assertLessEqual(got, sampled + 1e-12)
            self.assertGreater(got, sampled - 1e-3 * norm(sub(b, a)))

    def test_objects(self):
        seg = [0, 0, 0, 0, 0, 1, 0.1]
        sphere = {"shape": {"type": "sphere", "radius": 0.2}, "position": [1, 0, 0.5]}
        self.assertAlmostEqual(capsule_object_distance(seg, sphere), 0.7, places=12)
        cap = {"shape": {"type": "capsule", "radius": 0.2, "length": 2.0}, "position": [1, 0, 3],
               "orientation": [0, 0, 0, 1]}  # along z: from z = 2 to 4
        self.assertAlmostEqual(capsule_object_distance(seg, cap), math.sqrt(2) - 0.3, places=12)
        cap["orientation"] = qaxis([0, 1, 0], math.pi / 2)  # along x: from x = 0 to 2 at z = 3
        self.assertAlmostEqual(capsule_object_distance(seg, cap), 2.0 - 0.3, places=12)

    def test_quaternions(self):
        self.assertTrue(all(abs(a - b) < 1e-15 for a, b in zip(rotate(qaxis([0, 0, 1], math.pi / 2), [1, 0, 0]), [0, 1, 0])))
        q = qrpy(0.1, 0.2, 0.3)
        # rpy = Rz Ry Rx: x axis of the frame after yaw 0.3 and pitch 0.2.
        x = rotate(q, [1, 0, 0])
        want = [math.cos(0.3) * math.cos(0.2), math.sin(0.3) * math.cos(0.2), -math.sin(0.2)]
        self.assertTrue(all(abs(a - b) < 1e-12 for a, b in zip(x, want)))
        self.assertAlmostEqual(quat_difference(q, [-c for c in q]), 0.0, places=15)

    def test_fk(self):
        urdf = Urdf(scenario_urdf())
        zero = {j["name"]: 0.0 for j in urdf.joints.values()}
        poses = urdf.fk(zero)
        self.assertEqual(poses["base_link"], ([0, 0, 0], [0, 0, 0, 1]))
        self.assertTrue(all(abs(a - b) < 1e-12 for a, b in zip(poses["torso_2_link"][0], [0, 0, 1.04])))
        self.assertTrue(all(abs(a - b) < 1e-12 for a, b in zip(poses["arm_left_1_link"][0], [0, 0.25, 1.34])))
        # The left tool at zero: shoulder - (0.1 + 0.2 + 0.1 + 0.18 + 0.1) m straight down.
        self.assertTrue(all(abs(a - b) < 1e-12 for a, b in zip(poses["arm_left_tool_link"][0], [0, 0.25, 1.34 - 0.68])))
        # Yaw the torso 90°: the left shoulder moves from +y to -x.
        q = dict(zero, torso_1_joint=math.pi / 2)
        poses = urdf.fk(q)
        self.assertTrue(all(abs(a - b) < 1e-12 for a, b in zip(poses["arm_left_1_link"][0], [-0.25, 0, 1.34])))
        self.assertLess(quat_difference(poses["head_2_link"][1], qaxis([0, 0, 1], math.pi / 2)), 1e-15)
        # Elbow (axis -y) at 90° with the upper arm hanging down: the forearm points forward (+x).
        q = dict(zero, arm_left_4_joint=math.pi / 2)
        poses = urdf.fk(q)
        elbow = poses["arm_left_4_link"][0]
        self.assertTrue(all(abs(a - b) < 1e-12 for a, b in zip(elbow, [0, 0.25, 1.04])))
        tool = poses["arm_left_tool_link"][0]
        self.assertTrue(all(abs(a - b) < 1e-12 for a, b in zip(tool, [0.38, 0.25, 1.04])), tool)

    def test_chatter_and_rounding(self):
        self.assertEqual(rounding9(1.23456789), 5e-9)
        self.assertEqual(rounding9(0.0123), 5e-11)
        model = {"joints": [{"name": "j", "acceleration": 20.0}], "links": [], "capsules": [], "pairs": [], "rate": 500}

        class NoFk:
            def fk(self, q):
                return {}
        an = Analysis(model, {}, NoFk())
        frames = [{"time": i / 500, "tick": i, "held": False, "watchdog": False, "estop": False, "status": "solved",
                   "q": [0.0], "qdot": [v], "capsules": [], "links": [], "pairs": []}
                  for i, v in enumerate([0.0, 0.6, -0.6, 0.7, 0.1, -0.8])]
        frames.insert(3, dict(frames[3], tick=10))  # a gap: not a step
        for f in frames[4:]:
            f["tick"] += 8
        r = an.run(frames)
        self.assertEqual(r["steps"], 5)
        self.assertEqual(r["gaps"], 1)
        self.assertEqual(r["chatter"], 1)  # 0.6 -> -0.6 only (-0.6 -> 0.7 spans the gap; 0.1 is below 0.5)
        self.assertAlmostEqual(r["qdd"][0], 1.2 * 500, places=6)


if __name__ == "__main__":
    unittest.main(verbosity=2)
