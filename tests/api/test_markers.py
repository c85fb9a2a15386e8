#!/usr/bin/env python3
"""API tests of marker perception (docs/markers.md) through the real capstack-server: camera
images over WebSocket binary frames and HTTP posts, detections in the state stream, marker
obstacles the arm avoids, staleness, metrics and bad input.

Frames are rendered by capstack-tag-sequence (CAPSTACK_TAG_SEQUENCE, default
build/release/bin/capstack-tag-sequence) into a temporary directory; the test posts them itself.

    CAPSTACK_SERVER=... CAPSTACK_TAG_SEQUENCE=... python3 tests/api/test_markers.py [ClassName]
"""
import asyncio
import http.client
import json
import os
import struct
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import zlib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import ROOT, SCENARIO, Client, Server, ServerTest  # noqa: E402

TAG_SEQUENCE = os.environ.get("CAPSTACK_TAG_SEQUENCE", os.path.join(ROOT, "build", "release", "bin", "capstack-tag-sequence"))
D_S = 0.10  # the demo scenario's collision.objects.d_s


def render(out, *args):
    subprocess.run([TAG_SEQUENCE, "--scenario", SCENARIO, "--camera", "front", "--out", out, *args],
                   check=True, stdout=subprocess.DEVNULL, timeout=300)
    frames = sorted(os.listdir(os.path.join(out, "frames")))
    images = []
    for f in frames:
        with open(os.path.join(out, "frames", f), "rb") as fh:
            images.append(fh.read())
    with open(os.path.join(out, "truth.jsonl")) as fh:
        truth = [json.loads(line) for line in fh]
    return images, truth


def image_frame(camera, data, id_=None, stamp=None):
    header = {"type": "image", "camera": camera}
    if id_ is not None:
        header["id"] = id_
    if stamp is not None:
        header["stamp"] = stamp
    h = json.dumps(header).encode()
    return struct.pack("<I", len(h)) + h + data


def grey_png(width, height, value=128):
    """A uniform 8-bit grey PNG, written by hand (no imaging library needed)."""
    def chunk(kind, payload):
        return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF)
    raw = b"".join(b"\x00" + bytes([value]) * width for _ in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def post(server, path, body, headers=None):
    c = http.client.HTTPConnection("127.0.0.1", server.port, timeout=30)
    c.request("POST", path, body=body, headers=headers or {})
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status, data


def metric(server, name):
    _, _, body = server.get("/metrics")
    for line in body.decode().splitlines():
        if line.startswith(name + " "):
            return float(line.split()[1])
    raise AssertionError(f"no metric {name}")


class MarkersTest(ServerTest):
    # A generous lease: on a loaded machine a late heartbeat would hold the robot (the watchdog's
    # job), and a held arm cannot make way.
    args = ("--lease-timeout", "2")

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        # The ball (tag 0, 8 cm radius behind the tag) moving from 35 cm in front of and 15 cm beside
        # the right wrist to the wrist itself, at 10 frames per second.
        cls.images, cls.truth = render(os.path.join(cls.tmp.name, "approach"), "--frames", "64", "--fps", "10")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_tag_moving_towards_the_arm_is_avoided(self):
        async def body():
            c = await self.operator()
            stop = asyncio.Event()

            async def heartbeat():  # keep the lease: a lapsed lease would hold the robot
                while not stop.is_set():
                    await c.send({"type": "heartbeat"})
                    await asyncio.sleep(0.05)

            beat = asyncio.ensure_future(heartbeat())
            s0 = await c.fresh_state()
            self.assertIn("perception", s0)
            self.assertEqual([cam["name"] for cam in s0["perception"]["cameras"]], ["front", "head"])
            wrist0 = s0["targets"]["right_wrist"]["current"]
            min_d, min_at, seen_tag, velocities, held = float("inf"), None, False, [], False
            # The first 38 frames: the ball stops 15 cm short of where the wrist was (it would also press the
            # arm against the torso, which no controller could avoid).
            approach = self.images[:38]
            processed0 = metric(self.server, "capstack_camera_frames_processed_total")
            for k, image in enumerate(approach):
                await c.send(image_frame("front", image, id_=f"img{k}", stamp=time.time()))
                a = await c.reply(f"img{k}", timeout=10)
                self.assertEqual(a["type"], "ack", a)
                self.assertEqual(a["command"], "image")
                t_end = time.time() + 0.1
                while time.time() < t_end:  # sample the state stream between frames
                    s = await c.fresh_state()
                    cam = s["perception"]["cameras"][0]
                    if any(t["id"] == 0 and t["object"] == "ball" for t in cam["tags"]):
                        seen_tag = True
                    ball = [o for o in s["objects"] if o["name"] == "ball"]
                    held = held or s["held"]
                    if ball:
                        suffix = f"|object:{ball[0]['slot']}"
                        for p in s["pairs"]:
                            if p["name"].endswith(suffix) and p["d"] < min_d:
                                min_d, min_at = p["d"], (k, p["name"])
                        tracked = [o for o in s["perception"]["objects"] if o["name"] == "ball"][0]
                        if 12 < k < 37:
                            velocities.append(tracked["velocity"])
            self.assertTrue(seen_tag, "tag 0 in the state's perception.cameras")
            appeared = await c.event("object_appeared")
            self.assertEqual((appeared["object"], appeared["source"], appeared["role"], appeared["tag"]), ("ball", "markers", "obstacle", 0))
            s = await c.fresh_state()
            ball = [o for o in s["objects"] if o["name"] == "ball"][0]
            truth = self.truth[len(approach) - 1]["position"]
            err = sum((a - b) ** 2 for a, b in zip(ball["position"], truth)) ** 0.5
            self.assertLess(err, 0.03, f"perceived {ball['position']} vs true {truth}")
            # The object moves along (−0.35, 0.15, 0) (6.3 frames), ~4 cm/s at the rate we post; the estimate points that way.
            v = [sum(x[i] for x in velocities) / len(velocities) for i in range(3)]
            self.assertLess(v[0], -0.015, v)
            self.assertGreater(v[1], 0.005, v)
            self.assertGreater(-v[0], 1.5 * v[1], v)
            wrist = s["targets"]["right_wrist"]["current"]
            moved = sum((a - b) ** 2 for a, b in zip(wrist, wrist0)) ** 0.5
            print(f"\n[ markers ] closest distance ball-robot {min_d:.4f} m (d_s {D_S}), wrist moved {moved:.3f} m, "
                  f"final position error {err * 1000:.1f} mm, mean velocity {[round(x, 3) for x in v]}, closest at frame {min_at}", file=sys.stderr)
            self.assertGreater(moved, 0.05, "the arm made way for the ball (which ends 15 cm from where the wrist was)")
            # The velocity damper lets d approach d_s from above and never cross it as long as the obstacle
            # moves as its velocity says: the controller's copy of the ball moves continuously, a camera
            # frame's correction (pose noise ~1–2 mm here) is blended in with its rate added to the velocity
            # (tracking.blend). Measured: d_s − 0.4 mm at worst (a steady offset while the ball pushes the
            # arm onto its joint limits); 1 mm allowed for that and the linearisation over a tick. Without
            # the blending the ball jumped 1–3 mm towards the arm at each frame: d_s − 1…3 mm. Without
            # avoidance the ball would come within 2 cm of the wrist.
            self.assertFalse(held, "the robot was never held (watchdog, estop) during the approach")
            self.assertGreater(min_d, D_S - 0.001, "the distance stays above the safety distance")
            # No more frames: stale after 0.5 s, kept at its last pose, not moving.
            # (On a loaded machine a gap between our frames may already have made it stale once: skip such events.)
            while True:
                e = await c.event("object_stale", timeout=5)
                self.assertEqual((e["object"], e["source"], e.get("kept")), ("ball", "markers", True))
                s = await c.fresh_state()
                ball = [o for o in s["objects"] if o["name"] == "ball"][0]
                if ball["stale"]:
                    break
            self.assertEqual(ball["velocity"], [0, 0, 0])
            tracked = [o for o in s["perception"]["objects"] if o["name"] == "ball"][0]
            self.assertTrue(tracked["stale"])
            # Every processed frame saw the tag; a frame that came while detection was still busy with the
            # previous one was dropped (newest wins — under ASan detection can take longer than our 0.1 s).
            processed = metric(self.server, "capstack_camera_frames_processed_total") - processed0
            self.assertEqual(tracked["observations"], processed)
            self.assertGreaterEqual(processed, len(approach) // 2)
            # Seen again: back, with was_stale.
            await c.send(image_frame("front", approach[-1], id_="again"))
            self.assertEqual((await c.reply("again", timeout=10))["type"], "ack")
            e = await c.event("object_appeared", timeout=10)
            self.assertTrue(e.get("was_stale"))
            stop.set()
            await beat
            await c.close()
            self.assertGreaterEqual(metric(self.server, "capstack_camera_frames_processed_total"), 1)
            self.assertGreaterEqual(metric(self.server, "capstack_detection_seconds_count"), 1)
            self.assertGreaterEqual(metric(self.server, "capstack_tags_detected_total"), 1)
        self.run_async(body())

    def test_http_posts_latest_image_newest_wins_and_bad_input(self):
        async def body():
            srv = self.server
            c = await Client.connect(srv)  # before the posts: it must see their events
            status, data = post(srv, "/api/cameras/front/image", self.images[0],
                                {"Content-Type": "image/png", "X-Capture-Time": str(time.time())})
            self.assertEqual(status, 202, data)
            self.assertEqual(json.loads(data)["camera"], "front")
            await c.event("object_appeared", timeout=20)  # processed: now it is the camera's last good image
            status, ctype, data = srv.get("/api/cameras/front/image")
            self.assertEqual((status, ctype), (200, "image/png"))
            self.assertEqual(data, self.images[0])
            status, _, data = srv.get("/api/cameras")
            cams = json.loads(data)["cameras"]
            self.assertEqual(cams[0]["name"], "front")
            self.assertEqual(cams[1]["link"], "head_camera_link")
            self.assertEqual(srv.get("/api/cameras/head/image")[0], 404)  # nothing from it yet
            status, data = post(srv, "/api/cameras/nope/image", self.images[0], {"Content-Type": "image/png"})
            self.assertEqual((status, json.loads(data)["error"]), (404, "unknown_camera"))
            status, data = post(srv, "/api/cameras/front/image", b"not an image", {"Content-Type": "image/png"})
            self.assertEqual((status, json.loads(data)["error"]), (400, "invalid_image"))
            status, data = post(srv, "/api/cameras/front/image", b"x", {"Content-Type": "text/plain"})
            self.assertEqual(status, 415)
            status, data = post(srv, "/api/cameras/front/image", b"\x89PNG\r\n\x1a\n" + bytes(64))  # PNG signature, broken body
            self.assertEqual((status, json.loads(data)["error"]), (400, "invalid_image"))
            e = await c.event("camera_error", timeout=10)
            self.assertEqual((e["camera"], e["code"]), ("front", "invalid_image"))
            # A picture of the wrong size is refused with a clear message.
            status, data = post(srv, "/api/cameras/front/image", grey_png(320, 240), {"Content-Type": "image/png"})
            self.assertEqual((status, json.loads(data)["error"]), (400, "image_size_mismatch"))
            e = await c.event("camera_error", timeout=10)
            self.assertIn("640x480", e["message"])
            # Binary frames: operator only, then header checks.
            await c.send(image_frame("front", self.images[0], id_=1))
            self.assertEqual((await c.reply(1))["code"], "not_operator")
            self.assertEqual((await c.call({"type": "take_operator", "id": "op"}))["type"], "ack")
            await c.send(b"\x01\x02")
            self.assertEqual((await c.next(lambda m: m.get("type") == "error"))["code"], "invalid_message")
            await c.send(struct.pack("<I", 5) + b"{bad}" + self.images[0])
            self.assertEqual((await c.next(lambda m: m.get("type") == "error"))["code"], "parse_error")
            await c.send(struct.pack("<I", 1000) + b"{}")
            self.assertEqual((await c.next(lambda m: m.get("type") == "error"))["code"], "invalid_message")
            h = json.dumps({"type": "video", "camera": "front", "id": 2}).encode()
            await c.send(struct.pack("<I", len(h)) + h + self.images[0])
            self.assertEqual((await c.reply(2))["code"], "unknown_type")
            await c.send(image_frame("nope", self.images[0], id_=3))
            self.assertEqual((await c.reply(3))["code"], "unknown_camera")
            await c.send(image_frame("front", b"GIF89a", id_=4))
            self.assertEqual((await c.reply(4))["code"], "invalid_image")
            h = json.dumps({"type": "image", "camera": "front", "id": 5, "stamp": "now"}).encode()
            await c.send(struct.pack("<I", len(h)) + h + self.images[0])
            self.assertEqual((await c.reply(5))["code"], "invalid_field")
            # A burst faster than detection: the newest frame wins, every frame is either processed or dropped.
            before = {k: metric(srv, f"capstack_camera_frames_{k}_total") for k in ("received", "processed", "dropped")}
            for k, image in enumerate(self.images):
                await c.send(image_frame("front", image, id_=100 + k))
            for k in range(len(self.images)):
                self.assertEqual((await c.reply(100 + k, timeout=20))["type"], "ack")
            deadline = time.time() + 30
            while True:
                now = {k: metric(srv, f"capstack_camera_frames_{k}_total") for k in ("received", "processed", "dropped")}
                d = {k: now[k] - before[k] for k in now}
                if d["processed"] + d["dropped"] == d["received"] or time.time() > deadline:
                    break
                await asyncio.sleep(0.1)
            self.assertEqual(d["received"], len(self.images))
            self.assertEqual(d["processed"] + d["dropped"], d["received"], d)
            print(f"\n[ markers ] burst of {len(self.images)} frames: {d['processed']:.0f} processed, {d['dropped']:.0f} dropped",
                  file=sys.stderr)
            s = await c.fresh_state()
            self.assertEqual(s["perception"]["cameras"][0]["error"], None)
            self.assertGreaterEqual(s["perception"]["cameras"][0]["frames"], d["processed"])
            await c.close()
        self.run_async(body())


class MarkersTokenTest(ServerTest):
    args = ("--token", "s3cret")

    def test_http_post_needs_the_token(self):
        async def body():
            png = grey_png(640, 480)
            self.assertEqual(post(self.server, "/api/cameras/front/image", png, {"Content-Type": "image/png"})[0], 401)
            status, _ = post(self.server, "/api/cameras/front/image", png,
                             {"Content-Type": "image/png", "Authorization": "Bearer s3cret"})
            self.assertEqual(status, 202)
        self.run_async(body())


def norm(v):
    return sum(x * x for x in v) ** 0.5


def sub(a, b):
    return [x - y for x, y in zip(a, b)]


def task_error(state, name):
    for level in state["levels"]:
        for t in level["tasks"]:
            if t["name"] == name:
                return t["error"]
    raise AssertionError(f"no task {name} in the state")


def tracked(state, name):
    return [o for o in state["perception"]["objects"] if o["name"] == name][0]


class Beat:
    """Heartbeats in the background: a lapsed lease would hold the robot."""

    def __init__(self, c):
        self.c, self.stop = c, asyncio.Event()
        self.task = asyncio.ensure_future(self._run())

    async def _run(self):
        while not self.stop.is_set():
            await self.c.send({"type": "heartbeat"})
            await asyncio.sleep(0.05)

    async def end(self):
        self.stop.set()
        await self.task


async def post_frames(c, images, seconds, period=0.1, prefix="f"):
    """Send the frames over the WebSocket, cycling through them, one per `period` for `seconds`."""
    end, k = time.time() + seconds, 0
    while time.time() < end:
        await c.send(image_frame("front", images[k % len(images)], id_=f"{prefix}{k}", stamp=time.time()))
        a = await c.reply(f"{prefix}{k}", timeout=10)
        assert a["type"] == "ack", a
        k += 1
        await asyncio.sleep(period)


async def insert_above_posture(t, c, spec):
    """Insert a task on a new level just above the posture task (the posture level is full rank:
    nothing below it can move the robot)."""
    stack = json.loads(t.server.get("/api/model")[2])["stack"]
    level = [i for i, lv in enumerate(stack) if any(x["name"] == "posture" for x in lv)][0]
    a = await c.call({"type": "insert_task", "id": "ins-" + spec["name"], "level": level, "task": spec})
    t.assertEqual(a["type"], "ack", a)


class MarkersRolesTest(ServerTest):
    """Gaze and grasp roles end to end, and who owns the right wrist when a skeleton stream runs."""
    args = ("--lease-timeout", "2")

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        # A cup (tag 1, gaze) on the table to the robot's left front, still; a bottle (tag 2, grasp)
        # 12 cm in front of and 8 cm beside the right hand at home, still.
        cls.cup, cls.cup_truth = render(os.path.join(cls.tmp.name, "cup"), "--tag", "1", "--frames", "4",
                                        "--from", "0.7,0.1,1.15", "--to", "0.7,0.1,1.15", "--tilt", "10")
        cls.bottle, cls.bottle_truth = render(os.path.join(cls.tmp.name, "bottle"), "--tag", "2", "--frames", "4",
                                              "--from", "0.45,-0.3,1.0", "--to", "0.45,-0.3,1.0", "--tilt", "10")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_gaze_target_turns_the_head(self):
        async def body():
            c = await self.operator()
            beat = Beat(c)
            await insert_above_posture(self, c, {"name": "head_gaze", "type": "gaze", "link": "head_2_link", "gain": 5})
            s0 = await c.fresh_state()
            q0 = s0["q"]
            # The gaze task starts looking 1 m ahead (error 0); the first frame of the cup makes it look away.
            # The error is read from every state frame (sampling it after each image would miss the
            # peak when the machine is loaded: the head has turned by the time the sample comes).
            errors = []
            done = asyncio.Event()

            async def collect():
                seq = s0["seq"]
                while not done.is_set():
                    st = c.state
                    if st is not None and st["seq"] != seq:
                        seq = st["seq"]
                        errors.append(task_error(st, "head_gaze"))
                    await asyncio.sleep(0.004)
            collector = asyncio.ensure_future(collect())
            end = time.time() + 4.0
            k = 0
            while time.time() < end:
                await c.send(image_frame("front", self.cup[k % len(self.cup)], id_=f"c{k}", stamp=time.time()))
                self.assertEqual((await c.reply(f"c{k}", timeout=10))["type"], "ack")
                k += 1
                await asyncio.sleep(0.1)
            await c.fresh_state()
            done.set()
            await collector
            peak = errors.index(max(errors))
            err0 = errors[peak]
            s = await c.fresh_state()
            cup = tracked(s, "cup")
            truth = self.cup_truth[0]["position"]
            self.assertTrue(cup["seen"])
            self.assertIsNone(cup["missing_task"])
            target = s["targets"]["head_gaze"]["point"]
            self.assertLess(norm(sub(target, truth)), 0.03, f"gaze target {target} vs the cup at {truth}")
            # The gaze error (|v − u|, ~ the angle in rad) goes down as the head turns towards the cup.
            print(f"\n[ markers ] head gaze error {err0:.3f} → {errors[-1]:.4f}, target error "
                  f"{norm(sub(target, truth)) * 1000:.1f} mm", file=sys.stderr)
            self.assertGreater(err0, 0.3, "the cup is well off the head's initial view axis")
            self.assertLess(peak, 30, "the error peaks when the cup is first seen (within the first 0.5 s)")
            self.assertLess(errors[-1], 0.02)
            later = errors[peak:]
            self.assertTrue(all(b <= a + 0.02 for a, b in zip(later, later[1:])), f"goes down: {later}")
            model = json.loads(self.server.get("/api/model")[2])
            idx = {j["name"]: j["index"] for j in model["joints"]}
            self.assertGreater(s["q"][idx["head_1_joint"]] - q0[idx["head_1_joint"]], 0.05, "turned left")
            self.assertGreater(s["q"][idx["head_2_joint"]] - q0[idx["head_2_joint"]], 0.1, "pitched down")
            await beat.end()
            await c.close()
        self.run_async(body())

    def test_grasp_target_moves_the_hand_and_the_skeleton_stream_owns_the_arms(self):
        from test_skeleton import frame as skeleton_frame  # the synthetic operator of the skeleton tests
        async def body():
            c = await self.operator()
            beat = Beat(c)
            await insert_above_posture(self, c, {"name": "right_hand_gaze", "type": "gaze", "link": "arm_right_7_link",
                                                 "axis": [0, 0, -1], "gain": 2})
            truth = self.bottle_truth[0]["position"]
            # 1. A skeleton stream owns the arms: the grasp target waits (suspended_by), the wrist follows the skeleton.
            async def stream(seconds):
                end, k = time.time() + seconds, 0
                while time.time() < end:
                    await c.send(skeleton_frame("mediapipe_pose", time.time(), id=f"sk{time.time()}"))
                    await asyncio.sleep(1 / 30)
            sk = asyncio.ensure_future(stream(2.5))
            await asyncio.sleep(0.5)
            await post_frames(c, self.bottle, 1.5, prefix="b")
            await sk
            s = await c.fresh_state()
            bottle = tracked(s, "bottle")
            self.assertEqual(bottle["suspended_by"], "skeleton")
            e = await c.event("object_suspended", timeout=5)
            self.assertEqual((e["object"], e["task"], e["by"]), ("bottle", "right_wrist", "skeleton"))
            rw = s["targets"]["right_wrist"]
            self.assertGreater(norm(sub(rw["position"], truth)), 0.05, "the grasp target did not take the wrist task")
            skel_wrist = s["skeleton"]["targets"]["right_wrist"]
            hand = s["targets"]["skeleton"]["points"]
            print(f"\n[ markers ] while the skeleton streams: right_wrist target {norm(sub(rw['position'], truth)):.3f} m from the bottle",
                  file=sys.stderr)
            self.assertIsNotNone(skel_wrist)
            self.assertIsNotNone(hand)
            # 2. skeleton_clear hands the arms back: the wrist task and the hand's gaze go for the bottle.
            self.assertEqual((await c.call({"type": "skeleton_clear", "id": "clr"}))["type"], "ack")
            s0 = await c.fresh_state()
            gaze0 = task_error(s0, "right_hand_gaze")
            d0 = norm(sub(s0["targets"]["right_wrist"]["current"], truth))
            dists, gazes = [], []
            end, k = time.time() + 4.0, 0
            while time.time() < end:
                await c.send(image_frame("front", self.bottle[k % len(self.bottle)], id_=f"g{k}", stamp=time.time()))
                self.assertEqual((await c.reply(f"g{k}", timeout=10))["type"], "ack")
                k += 1
                await asyncio.sleep(0.1)
                s = await c.fresh_state()
                dists.append(norm(sub(s["targets"]["right_wrist"]["current"], truth)))
                gazes.append(task_error(s, "right_hand_gaze"))
            e = await c.event("object_resumed", timeout=5)
            self.assertEqual(e["object"], "bottle")
            s = await c.fresh_state()
            bottle = tracked(s, "bottle")
            self.assertIsNone(bottle["suspended_by"])
            self.assertIsNone(bottle["missing_task"])
            target = s["targets"]["right_wrist"]["position"]
            print(f"[ markers ] grasp: wrist–bottle {d0:.3f} → {dists[-1]:.4f} m, target error {norm(sub(target, truth)) * 1000:.1f} mm, "
                  f"hand gaze error {gaze0:.3f} → {gazes[-1]:.3f}", file=sys.stderr)
            self.assertLess(norm(sub(target, truth)), 0.02, f"wrist target {target} vs the bottle at {truth}")
            self.assertGreater(d0, 0.08)
            self.assertLess(dists[-1], 0.02, "the hand reached the bottle")
            self.assertLess(gazes[-1], 0.5 * gaze0, "the hand turned towards the bottle")
            await beat.end()
            await c.close()
        self.run_async(body())


def scenario_with_perception(extra):
    """The bundled scenario with absolute paths and its perception inline, updated by `extra`, in a temp file."""
    with open(SCENARIO) as f:
        doc = json.load(f)
    base = os.path.dirname(SCENARIO)
    for k in ("urdf", "capsules", "srdf"):
        doc["robot"][k] = os.path.join(base, doc["robot"][k])
    with open(os.path.join(base, doc["perception"])) as f:
        doc["perception"] = json.load(f)
    doc["perception"].update(extra)
    f = tempfile.NamedTemporaryFile("w", suffix=".json", delete=False)
    json.dump(doc, f)
    f.close()
    return f.name


class MarkersTargetModesTest(ServerTest):
    """Object or operator (docs/markers.md): the bottle's reach task right_wrist in the modes
    operator (from the scenario), object and blend, switched at run time, and bad input."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.bottle, _ = render(os.path.join(cls.tmp.name, "bottle"), "--tag", "2", "--frames", "4",
                               "--from", "0.45,-0.3,1.0", "--to", "0.45,-0.3,1.0", "--tilt", "10")
        cls.scenario = scenario_with_perception({"target_modes": {"right_wrist": "operator"}})

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()
        os.unlink(cls.scenario)

    def setUp(self):
        self.args = ("--scenario", self.scenario, "--lease-timeout", "2")
        super().setUp()

    def test_modes_from_the_scenario_and_switched_at_run_time(self):
        async def body():
            model = json.loads(self.server.get("/api/model")[2])
            self.assertEqual(model["target_modes"]["right_wrist"], {"mode": "operator", "weight": None, "objects": ["bottle"]})
            self.assertEqual(model["target_modes"]["head_gaze"], {"mode": "object", "weight": None, "objects": ["cup"]})
            self.assertEqual(model["target_modes"]["right_hand_gaze"]["objects"], ["bottle"])
            c = await self.operator()
            beat = Beat(c)
            # Bad input: nothing changes, the server runs on.
            bad = [({"task": "right_wrist", "mode": "robot"}, "invalid_field", "mode: expected"),
                   ({"task": "right_wrist", "mode": "object", "weight": 0.5}, "invalid_field", "weight: only for mode"),
                   ({"task": "right_wrist", "mode": "blend", "weight": 1.5}, "out_of_range", "weight: must be in [0, 1]"),
                   ({"task": "right_wrist", "mode": "blend", "weight": "half"}, "invalid_field", "weight: expected a number"),
                   ({"task": "right_wrist", "mode": "blend", "share": 0.5}, "invalid_field", "share: unknown field"),
                   ({"mode": "blend"}, "invalid_field", "task: missing"),
                   ({"task": "left_wrist", "mode": "operator"}, "unknown_task", "no object of the perception map steers task 'left_wrist'")]
            for k, (fields, code, text) in enumerate(bad):
                e = await c.call({"type": "set_target_mode", "id": f"bad{k}", **fields})
                self.assertEqual((e["type"], e.get("code")), ("error", code), e)
                self.assertIn(text, e["message"])
            # 1. operator (the scenario's mode): the bottle is tracked but never written into the task.
            p_op = [0.35, -0.4, 1.1]
            a = await c.call({"type": "set_targets", "id": "t1", "targets": {"right_wrist": {"position": p_op}}})
            self.assertEqual(a["type"], "ack", a)
            await post_frames(c, self.bottle, 0.8, prefix="a")
            s = await c.fresh_state()
            bottle = tracked(s, "bottle")
            self.assertTrue(bottle["seen"] and not bottle["stale"])
            self.assertEqual(s["perception"]["target_modes"]["right_wrist"], {"mode": "operator", "weight": None, "steered_by": None})
            self.assertLess(norm(sub(s["targets"]["right_wrist"]["position"], p_op)), 1e-5, "the operator's target stands")
            a = await c.call({"type": "set_targets", "id": "t2", "targets": {"right_wrist": {"position": p_op}}})
            self.assertEqual(a["type"], "ack", a)
            await c.event("object_stale", timeout=5)  # and going stale writes nothing either
            s = await c.fresh_state()
            self.assertLess(norm(sub(s["targets"]["right_wrist"]["position"], p_op)), 1e-5)
            # 2. object: the bottle takes the wrist (with an event), the operator's set_targets is refused.
            a = await c.call({"type": "set_target_mode", "id": "m1", "task": "right_wrist", "mode": "object"})
            self.assertEqual((a["type"], a["mode"], a["weight"], a["objects"]), ("ack", "object", None, ["bottle"]), a)
            e = await c.event("target_mode")
            self.assertEqual((e["task"], e["mode"]), ("right_wrist", "object"))
            await post_frames(c, self.bottle, 0.6, prefix="b")
            e = await c.event("target_steering")
            self.assertEqual((e["task"], e["mode"], e["object"]), ("right_wrist", "object", "bottle"))
            s = await c.fresh_state()
            self.assertEqual(s["perception"]["target_modes"]["right_wrist"]["steered_by"], "bottle")
            self.assertLess(norm(sub(s["targets"]["right_wrist"]["position"], tracked(s, "bottle")["position"])), 1e-5)
            e = await c.call({"type": "set_targets", "id": "t3", "targets": {"right_wrist": {"position": p_op}}})
            self.assertEqual((e["type"], e.get("code")), ("error", "task_owned"), e)
            self.assertIn("'bottle'", e["message"])
            # 3. blend, a quarter the object's: target = 0.75 operator + 0.25 object.
            a = await c.call({"type": "set_target_mode", "id": "m2", "task": "right_wrist", "mode": "blend", "weight": 0.25})
            self.assertEqual((a["type"], a["mode"], a["weight"]), ("ack", "blend", 0.25), a)
            a = await c.call({"type": "set_targets", "id": "t4", "targets": {"right_wrist": {"position": p_op}}})
            self.assertEqual(a["type"], "ack", a)
            await post_frames(c, self.bottle, 0.4, prefix="c")
            s = await c.fresh_state()
            obj = tracked(s, "bottle")["position"]
            want = [0.75 * a_ + 0.25 * b_ for a_, b_ in zip(p_op, obj)]
            got = s["targets"]["right_wrist"]["position"]
            print(f"\n[ markers ] blend 0.25: target {norm(sub(got, want)) * 1000:.3f} mm from 0.75 operator + 0.25 bottle, "
                  f"{norm(sub(got, p_op)) * 1000:.1f} mm from the operator's", file=sys.stderr)
            self.assertLess(norm(sub(got, want)), 1e-5)
            self.assertGreater(norm(sub(got, p_op)), 0.01, "the bottle pulls the target")
            self.assertEqual(s["perception"]["target_modes"]["right_wrist"], {"mode": "blend", "weight": 0.25, "steered_by": "bottle"})
            model = json.loads(self.server.get("/api/model")[2])
            self.assertEqual(model["target_modes"]["right_wrist"], {"mode": "blend", "weight": 0.25, "objects": ["bottle"]})
            await beat.end()
            await c.close()
        self.run_async(body())


class MarkersTargetModesNoPerceptionTest(ServerTest):
    def setUp(self):
        from test_robot_backend import scenario_with  # the bundled scenario without perception
        self.scenario = scenario_with({})
        self.args = ("--scenario", self.scenario)
        super().setUp()

    def tearDown(self):
        super().tearDown()
        os.unlink(self.scenario)

    def test_not_supported(self):
        async def body():
            c = await self.operator()
            e = await c.call({"type": "set_target_mode", "id": 1, "task": "right_wrist", "mode": "operator"})
            self.assertEqual((e["type"], e.get("code")), ("error", "not_supported"), e)
            self.assertEqual(json.loads(self.server.get("/api/model")[2])["target_modes"], {})
            await c.close()
        self.run_async(body())


class MarkersLinkCameraTest(ServerTest):
    """A camera on the head: detections land at the right world pose whatever the head's pose."""

    def test_head_camera_follows_the_head(self):
        async def body():
            c = await self.operator()
            beat = Beat(c)
            self.assertEqual((await c.call({"type": "estop", "id": "stop"}))["type"], "ack")  # nothing moves while we look
            with tempfile.TemporaryDirectory() as tmp:
                for k, (h1, h2) in enumerate([(0.0, 0.0), (0.6, 0.35), (-0.5, -0.3)]):
                    joints = f"head_1_joint={h1},head_2_joint={h2}"
                    a = await c.call({"type": "set_joint_positions", "id": f"q{k}", "positions": {"head_1_joint": h1, "head_2_joint": h2}})
                    self.assertEqual(a["type"], "ack", a)
                    # The ball 1.1 m ahead of the camera, a little right of and above the optical axis.
                    out = os.path.join(tmp, f"head{k}")
                    subprocess.run([TAG_SEQUENCE, "--scenario", SCENARIO, "--camera", "head", "--out", out, "--frames", "3",
                                    "--joints", joints, "--in-camera", "--from", "0.1,-0.05,1.1", "--to", "0.1,-0.05,1.1"],
                                   check=True, stdout=subprocess.DEVNULL, timeout=300)
                    with open(os.path.join(out, "truth.jsonl")) as fh:
                        truth = json.loads(fh.readline())["position"]
                    for f in sorted(os.listdir(os.path.join(out, "frames"))):
                        with open(os.path.join(out, "frames", f), "rb") as fh:
                            await c.send(image_frame("head", fh.read(), id_=f"h{k}{f}", stamp=time.time()))
                        self.assertEqual((await c.reply(f"h{k}{f}", timeout=10))["type"], "ack")
                    deadline = time.time() + 20
                    while True:
                        s = await c.fresh_state()
                        cam = s["perception"]["cameras"][1]
                        ball = [o for o in s["objects"] if o["name"] == "ball"]
                        if cam["frames"] >= 3 * (k + 1) and ball or time.time() > deadline:
                            break
                        await asyncio.sleep(0.05)
                    self.assertTrue(ball, "the ball was seen by the head camera")
                    self.assertEqual(tracked(s, "ball")["camera"], "head")
                    err = norm(sub(ball[0]["position"], truth))
                    print(f"\n[ markers ] head camera at head ({h1}, {h2}): ball at {[round(x, 3) for x in ball[0]['position']]}, "
                          f"true {[round(x, 3) for x in truth]}, error {err * 1000:.1f} mm", file=sys.stderr)
                    # A camera left at its home pose would be off by ~0.5 m for the turned head.
                    self.assertLess(err, 0.02)
            await beat.end()
            await c.close()
        self.run_async(body())


class MarkersCaptureTest(ServerTest):
    """--camera: a Motion-JPEG video file read with OpenCV; a missing or broken source is an error the server survives."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.video = os.path.join(cls.tmp.name, "ball.avi")
        # 40 frames (4 s at 10 fps) of the ball standing still 0.6 m from the robot.
        subprocess.run([TAG_SEQUENCE, "--scenario", SCENARIO, "--camera", "front", "--out", os.path.join(cls.tmp.name, "v"),
                        "--frames", "40", "--fps", "10", "--from", "0.8,-0.15,1.05", "--to", "0.8,-0.15,1.05",
                        "--video", cls.video], check=True, stdout=subprocess.DEVNULL, timeout=300)
        with open(os.path.join(cls.tmp.name, "v", "truth.jsonl")) as fh:
            cls.truth = json.loads(fh.readline())["position"]
        cls.broken = os.path.join(cls.tmp.name, "broken.avi")
        with open(cls.broken, "wb") as fh:
            fh.write(b"RIFF\x00\x00\x00\x00AVI " + bytes(200))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def setUp(self):
        pass  # each test starts its own server

    def tearDown(self):
        pass

    def test_video_file_is_read_and_the_tag_found(self):
        self.assertGreater(os.path.getsize(self.video), 10000)
        self.server = Server("--camera", self.video, "--camera-name", "front")

        async def body():
            c = await Client.connect(self.server)
            deadline = time.time() + 30
            while True:
                s = await c.fresh_state()
                ball = [o for o in s["objects"] if o["name"] == "ball"]
                if ball or time.time() > deadline:
                    break
                await asyncio.sleep(0.05)
            self.assertTrue(ball, "the ball from the video file is in the state")
            err = norm(sub(ball[0]["position"], self.truth))
            cam = s["perception"]["cameras"][0]
            print(f"\n[ markers ] --camera video: {cam['frames']} frames processed, ball error {err * 1000:.1f} mm", file=sys.stderr)
            self.assertLess(err, 0.02)
            self.assertIsNone(cam["error"])
            self.assertEqual((cam["width"], cam["height"]), (640, 480))
            status, ctype, _ = self.server.get("/api/cameras/front/image")  # the capture's preview
            self.assertEqual((status, ctype), (200, "image/jpeg"))
            await c.close()
        try:
            self.run_async(body())
        finally:
            self.assertEqual(self.server.stop(), 0, "".join(self.server.log))

    def test_missing_and_broken_sources_are_reported_and_the_server_runs_on(self):
        for source in ("/nonexistent/camera.avi", self.broken, "/dev/video99"):
            with self.subTest(source=source):
                self.server = Server("--camera", source)

                async def body():
                    c = await Client.connect(self.server)
                    s = await c.fresh_state()
                    err = s["perception"]["cameras"][0]["error"]
                    self.assertIsNotNone(err, "the camera's state names the failure")
                    self.assertIn("cannot open", err)
                    self.assertIn(source, err)
                    self.assertEqual(self.server.get("/healthz")[0], 200)
                    self.assertEqual((await c.call({"type": "take_operator", "id": 1}))["type"], "ack")  # commands still work
                    await c.close()
                try:
                    self.run_async(body())
                finally:
                    self.assertEqual(self.server.stop(), 0, "".join(self.server.log))
                self.assertIn("cannot open", "".join(self.server.log))


class MarkersRecordTest(ServerTest):
    """--record keeps camera images (image records, files next to the recording); replay.py plays them back."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.rec = os.path.join(cls.tmp.name, "rec.jsonl")
        cls.images, cls.truth = render(os.path.join(cls.tmp.name, "approach"), "--frames", "6", "--fps", "10")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    args = ()

    def setUp(self):
        self.server = Server("--record", self.rec)

    def test_record_then_replay(self):
        async def body():
            c = await self.operator()
            for k in range(3):  # WebSocket binary frames
                await c.send(image_frame("front", self.images[k], id_=f"i{k}", stamp=time.time()))
                self.assertEqual((await c.reply(f"i{k}", timeout=10))["type"], "ack")
                await asyncio.sleep(0.1)
            a = await c.call({"type": "set_object", "id": "o", "name": "box", "position": [1.5, 0.0, 1.0],
                              "shape": {"type": "sphere", "radius": 0.05}})
            self.assertEqual(a["type"], "ack", a)
            for k in range(3, 5):  # HTTP posts
                status, _ = post(self.server, "/api/cameras/front/image", self.images[k], {"Content-Type": "image/png"})
                self.assertEqual(status, 202)
                await asyncio.sleep(0.1)
            await c.send(image_frame("nope", self.images[5], id_="bad"))  # refused: not recorded
            self.assertEqual((await c.reply("bad"))["code"], "unknown_camera")
            await c.close()
        self.run_async(body())
        self.assertEqual(self.server.stop(), 0, "".join(self.server.log))
        with open(self.rec) as fh:
            lines = [json.loads(line) for line in fh]
        self.assertEqual(lines[0]["recording"], "capstack")
        records = lines[1:]
        images = [r["image"] for r in records if "image" in r]
        msgs = [r["msg"] for r in records if "msg" in r]
        self.assertEqual(len(images), 5, records)
        self.assertEqual([m["type"] for m in msgs], ["set_object"])
        ts = [r["t"] for r in records]
        self.assertEqual(ts, sorted(ts), "in time order")
        self.assertGreater(ts[-1], 0.3)
        for k, im in enumerate(images):
            self.assertEqual(im["camera"], "front")
            self.assertFalse(os.path.isabs(im["file"]))
            with open(os.path.join(os.path.dirname(self.rec), im["file"]), "rb") as fh:
                self.assertEqual(fh.read(), self.images[k], f"image {k} stored byte for byte")
        # Replay into a fresh server: the images arrive as binary frames, the tag is detected again.
        self.server = Server()
        try:
            async def watch():
                c = await Client.connect(self.server)
                proc = await asyncio.create_subprocess_exec(sys.executable, os.path.join(ROOT, "clients", "replay.py"),
                                                            "--url", self.server.url(), self.rec,
                                                            stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.STDOUT)
                out, _ = await asyncio.wait_for(proc.communicate(), 60)
                self.assertEqual(proc.returncode, 0, out.decode())
                e = await c.event("object_appeared", timeout=10)
                names = {e["object"]}
                try:
                    while True:
                        names.add((await c.event("object_appeared", timeout=2))["object"])
                except (AssertionError, asyncio.TimeoutError):
                    pass
                self.assertEqual(names, {"ball", "box"})
                await c.close()
            self.run_async(watch())
            self.assertEqual(metric(self.server, "capstack_camera_frames_received_total"), 5)
        finally:
            self.assertEqual(self.server.stop(), 0)

    def tearDown(self):
        pass


def png_bomb():
    """A 389 KB PNG declaring 20000x20000 grey pixels (400 MB when decoded), every CRC right."""
    def chunk(kind, payload):
        return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF)
    z = zlib.compressobj(9)
    rows = bytes(20001 * 100)
    idat = b"".join(z.compress(rows) for _ in range(200)) + z.flush()
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 20000, 20000, 8, 0, 0, 0, 0)) +
            chunk(b"IDAT", idat) + chunk(b"IEND", b""))


def jpeg_declaring(jpeg, width, height):
    """`jpeg` with its frame header (SOF0/SOF2) rewritten to declare width x height."""
    b, i = bytearray(jpeg), 2
    while i + 9 < len(b):
        marker, length = b[i + 1], struct.unpack(">H", b[i + 2:i + 4])[0]
        if marker in (0xC0, 0xC1, 0xC2):
            b[i + 5:i + 9] = struct.pack(">HH", height, width)
            return bytes(b)
        i += 2 + length
    raise AssertionError("no frame header")


def rss_kb(pid):
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise AssertionError("no VmRSS")


class Http:
    """One keep-alive HTTP connection (so that a timed request is the server's work, not a connect)."""

    def __init__(self, server):
        self.c = http.client.HTTPConnection("127.0.0.1", server.port, timeout=30)

    def post(self, path, body, headers=None):
        t0 = time.perf_counter()
        self.c.request("POST", path, body=body, headers=headers or {})
        r = self.c.getresponse()
        data = r.read()
        return r.status, json.loads(data), time.perf_counter() - t0

    def close(self):
        self.c.close()


def camera_state(state, name):
    return [cam for cam in state["perception"]["cameras"] if cam["name"] == name][0]


class MarkersImagesTest(ServerTest):
    """Hostile and broken camera images: refused by their header before any decoding, truncated
    JPEGs and corrupt PNGs as invalid_image, the preview keeps the last good image, and one
    camera's input does not delay another's."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.jpegs, _ = render(os.path.join(cls.tmp.name, "jpg"), "--frames", "3", "--format", "jpg")
        cls.pngs, _ = render(os.path.join(cls.tmp.name, "png"), "--frames", "2")
        cls.png_bomb = png_bomb()
        cls.jpeg_bomb = jpeg_declaring(cls.jpegs[0], 20000, 20000)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_bombs_are_refused_by_their_header(self):
        async def body():
            srv = self.server
            c = await Client.connect(srv)
            h = Http(srv)
            # A good image first: the server's memory after its first decode and detection is the baseline.
            self.assertEqual(h.post("/api/cameras/front/image", self.jpegs[0])[0], 202)
            await c.event("object_appeared", timeout=20)
            processed0 = metric(srv, "capstack_camera_frames_processed_total")
            rss0 = rss_kb(srv.proc.pid)
            # Each bomb interleaved with a body of the same size that is refused by its first bytes (not an
            # image): the difference is the server's work on the bomb's header; the rest is moving the bytes.
            times = {}
            for name, bomb in (("png", self.png_bomb), ("jpeg", self.jpeg_bomb)):
                times[name], times[name + " baseline"] = [], []
                for _ in range(5):
                    status, answer, dt = h.post("/api/cameras/front/image", bomb)
                    self.assertEqual((status, answer["error"]), (400, "image_too_large"), answer)
                    self.assertIn("20000x20000", answer["message"])
                    self.assertNotIn("OpenCV", answer["message"])
                    times[name].append(dt)
                    status, answer, dt = h.post("/api/cameras/front/image", b"x" * len(bomb))
                    self.assertEqual((status, answer["error"]), (400, "invalid_image"))
                    times[name + " baseline"].append(dt)
            e = await c.event("camera_error", timeout=10)
            self.assertEqual((e["camera"], e["code"]), ("front", "image_too_large"))
            rss1 = rss_kb(srv.proc.pid)
            median = {k: sorted(v)[len(v) // 2] for k, v in times.items()}
            print(f"\n[ markers ] bombs refused, median round trip (ms): " +
                  ", ".join(f"{k} {v * 1e3:.2f}" for k, v in median.items()) +
                  f"; server RSS {rss0} -> {rss1} kB", file=sys.stderr)
            for name in ("png", "jpeg"):
                self.assertLess(median[name] - median[name + " baseline"], 0.010, f"{name}: the header check")
            self.assertLess(median["jpeg"], 0.010, "the JPEG bomb (its bytes are few): the whole round trip")
            # One decode of a 20000x20000 bomb takes 400 MB (grey) to 1.2 GB; a quarter of that is the bound, as
            # the bodies themselves pass through the allocator (AddressSanitizer's quarantine keeps ~20 MB of them).
            self.assertLess(rss1 - rss0, 100 * 1024, "memory stays flat (a decode would take 400 MB)")
            self.assertEqual(metric(srv, "capstack_camera_frames_processed_total"), processed0, "nothing was decoded")
            # The camera's size is checked the same way, and over the WebSocket too.
            status, answer, _ = h.post("/api/cameras/front/image", grey_png(320, 240))
            self.assertEqual((status, answer["error"]), (400, "image_size_mismatch"))
            self.assertIn("the image is 320x240, the camera is configured for 640x480", answer["message"])
            e = await c.event("camera_error", timeout=10)
            self.assertEqual(e["code"], "image_size_mismatch")
            self.assertEqual((await c.call({"type": "take_operator", "id": "op"}))["type"], "ack")
            await c.send(image_frame("front", self.jpeg_bomb, id_="bomb"))
            self.assertEqual((await c.reply("bomb"))["code"], "image_too_large")
            # A good image clears the camera's error.
            self.assertEqual(h.post("/api/cameras/front/image", self.jpegs[1])[0], 202)
            deadline = time.time() + 20
            while camera_state(await c.fresh_state(), "front")["error"] is not None:
                self.assertLess(time.time(), deadline, "the error clears")
                await asyncio.sleep(0.05)
            h.close()
            await c.close()
        self.run_async(body())

    def test_broken_images_are_invalid_and_the_preview_keeps_the_last_good_one(self):
        async def body():
            srv = self.server
            c = await Client.connect(srv)
            h = Http(srv)
            good = self.jpegs[0]
            self.assertEqual(h.post("/api/cameras/front/image", good)[0], 202)
            await c.event("object_appeared", timeout=20)
            for fraction in (0.5, 0.9):
                cut = self.jpegs[1][:int(len(self.jpegs[1]) * fraction)]
                status, answer, _ = h.post("/api/cameras/front/image", cut)
                self.assertEqual(status, 202, answer)  # its header is fine: decoding finds the damage
                e = await c.event("camera_error", timeout=10)
                self.assertEqual((e["camera"], e["code"]), ("front", "invalid_image"), e)
                self.assertIn("Premature end of JPEG file", e["message"])
                status, ctype, data = srv.get("/api/cameras/front/image")
                self.assertEqual((status, ctype), (200, "image/jpeg"))
                self.assertEqual(data, good, f"the preview is still the last good image after a JPEG cut at {fraction:.0%}")
                self.assertEqual(h.post("/api/cameras/front/image", good)[0], 202)  # good again: the next error is an event again
                deadline = time.time() + 20
                while camera_state(await c.fresh_state(), "front")["error"] is not None:
                    self.assertLess(time.time(), deadline)
                    await asyncio.sleep(0.05)
            # Broken PNGs are refused by their chunks at once.
            png = self.pngs[0]
            status, answer, _ = h.post("/api/cameras/front/image", png[:len(png) // 2])
            self.assertEqual((status, answer["error"]), (400, "invalid_image"))
            self.assertIn("truncated PNG", answer["message"])
            flipped = bytearray(png)
            flipped[len(png) // 2] ^= 0x10
            status, answer, _ = h.post("/api/cameras/front/image", bytes(flipped))
            self.assertEqual((status, answer["error"]), (400, "invalid_image"))
            self.assertIn("CRC error in chunk IDAT", answer["message"])
            self.assertEqual(srv.get("/api/cameras/front/image")[2], good)
            h.close()
            await c.close()
        self.run_async(body())

    def test_one_camera_does_not_delay_another(self):
        async def body():
            srv = self.server
            c = await Client.connect(srv)
            stop = threading.Event()
            fed = {"bombs": 0, "broken": 0, "good": 0}

            def feed_a():  # camera front: bombs, truncated JPEGs and good frames, as fast as they are taken
                a = Http(srv)
                k = 0
                while not stop.is_set():
                    kind = ("bombs", "broken", "good")[k % 3]
                    image = {"bombs": self.png_bomb if k % 2 else self.jpeg_bomb, "broken": self.jpegs[2][:len(self.jpegs[2]) // 2],
                             "good": self.jpegs[k % 2]}[kind]
                    a.post("/api/cameras/front/image", image)
                    fed[kind] += 1
                    k += 1
                a.close()

            async def latencies(n):
                b = Http(srv)
                out = []
                for k in range(n):
                    before = camera_state(await c.fresh_state(), "head")["frames"]
                    t0 = time.perf_counter()
                    self.assertEqual(b.post("/api/cameras/head/image", self.jpegs[k % 2])[0], 202)
                    while camera_state(c.state, "head")["frames"] <= before:
                        self.assertLess(time.perf_counter() - t0, 10, "camera head's image is processed")
                        await asyncio.sleep(0.002)
                    out.append(time.perf_counter() - t0)
                b.close()
                return out

            quiet = await latencies(5)
            feeder = threading.Thread(target=feed_a)
            feeder.start()
            try:
                await asyncio.sleep(0.5)
                loaded = await latencies(10)
            finally:
                stop.set()
                feeder.join()
            print(f"\n[ markers ] camera head: post -> processed (in the state stream) {max(quiet) * 1e3:.0f} ms alone, "
                  f"median {sorted(loaded)[len(loaded) // 2] * 1e3:.0f} ms / worst {max(loaded) * 1e3:.0f} ms while front "
                  f"was fed {fed}", file=sys.stderr)
            self.assertGreater(fed["bombs"] + fed["broken"] + fed["good"], 10)
            # The documented bound (docs/markers.md); the ASan build (scripts/test.sh sets ASAN_OPTIONS) detects ~5x slower.
            self.assertLess(max(loaded), 2.0 if "ASAN_OPTIONS" in os.environ else 0.5)
            await c.close()
        self.run_async(body())


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]] + sys.argv[1:], verbosity=2)
