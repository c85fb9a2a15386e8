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
import time
import unittest
import zlib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import ROOT, SCENARIO, Client, ServerTest  # noqa: E402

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
            min_d, min_at, seen_tag, velocities = float("inf"), None, False, []
            # The first 38 frames: the ball stops 15 cm short of where the wrist was (it would also press the
            # arm against the torso, which no controller could avoid).
            approach = self.images[:38]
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
            # The velocity damper lets d approach d_s from above; each camera frame corrects the obstacle's
            # pose a little (pose noise ~1–2 mm at this range), and on a loaded machine late control ticks
            # let the obstacle (moving in wall time) gain on the simulated arm (moving per tick): 1 cm
            # allowed. Without avoidance the ball would come within 2 cm of the wrist.
            self.assertGreater(min_d, D_S - 0.01, "the distance stays above the safety distance")
            # No more frames: stale after 0.5 s, kept at its last pose, not moving.
            e = await c.event("object_stale", timeout=5)
            self.assertEqual((e["object"], e["source"], e.get("kept")), ("ball", "markers", True))
            s = await c.fresh_state()
            ball = [o for o in s["objects"] if o["name"] == "ball"][0]
            self.assertTrue(ball["stale"])
            self.assertEqual(ball["velocity"], [0, 0, 0])
            tracked = [o for o in s["perception"]["objects"] if o["name"] == "ball"][0]
            self.assertTrue(tracked["stale"])
            self.assertEqual(tracked["observations"], len(approach))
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
            self.assertEqual(status, 202)
            e = await c.event("camera_error", timeout=10)
            self.assertEqual(e["camera"], "front")
            # A picture of the wrong size is refused with a clear message.
            self.assertEqual(post(srv, "/api/cameras/front/image", grey_png(320, 240), {"Content-Type": "image/png"})[0], 202)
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


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]] + sys.argv[1:], verbosity=2)
