#!/usr/bin/env python3
"""Scripted API tests for capstack-server: each test class starts the real binary on a free port
and talks to it over HTTP and WebSocket like a teleop client (docs/protocol.md).

    CAPSTACK_SERVER=build/release/bin/capstack-server python3 tests/api/test_server.py [ClassName]
"""
import asyncio
import http.client
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import unittest

import websockets

ROOT = os.environ.get("CAPSTACK_SOURCE_DIR", os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))
SERVER = os.environ.get("CAPSTACK_SERVER", os.path.join(ROOT, "build", "release", "bin", "capstack-server"))
SCENARIO = os.path.join(ROOT, "models", "reemh", "scenario.json")


class Server:
    def __init__(self, *args):
        # The bundled scenario unless the test starts the server on a URDF of its own.
        scenario = [] if "--urdf" in args else ["--scenario", SCENARIO]
        self.proc = subprocess.Popen([SERVER, "--port", "0", *scenario, *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.log = []
        deadline = time.time() + 60
        self.port = None
        while time.time() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            self.log.append(line)
            m = re.search(r"listening on http://127\.0\.0\.1:(\d+)/", line)
            if m:
                self.port = int(m.group(1))
                break
        if self.port is None:
            self.proc.kill()
            raise RuntimeError("server did not start:\n" + "".join(self.log) + self.proc.stdout.read())

    def url(self, path="/ws"):
        return f"ws://127.0.0.1:{self.port}{path}"

    def get(self, path, headers=None, method="GET"):
        c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=10)
        c.request(method, path, headers=headers or {})
        r = c.getresponse()
        body = r.read()
        c.close()
        return r.status, r.getheader("Content-Type"), body

    def stop(self, sig=signal.SIGTERM):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            rest, _ = self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rest, _ = self.proc.communicate()
        self.log.append(rest or "")
        return self.proc.returncode


def stalled_client(port):
    """A raw TCP client with a tiny receive buffer that upgrades to WebSocket and never reads."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
    sock.connect(("127.0.0.1", port))
    sock.sendall(b"GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                 b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n")
    return sock


class Client:
    """A WebSocket client that keeps the latest state and queues everything else."""

    def __init__(self, ws):
        self.ws = ws
        self.hello = None
        self.state = None
        self.states = 0
        self.frames = []  # (seq, control time, stamp) of every state frame received
        self.messages = asyncio.Queue()
        self.backlog = []  # received but not yet asked for
        self.task = None

    @classmethod
    async def connect(cls, server, **kw):
        ws = await websockets.connect(server.url(), max_size=None, max_queue=None, **kw)
        c = cls(ws)
        c.hello = json.loads(await ws.recv())
        c.task = asyncio.ensure_future(c._pump())
        return c

    async def _pump(self):
        try:
            async for raw in self.ws:
                m = json.loads(raw)
                if m.get("type") == "state":
                    self.on_state(m)
                else:
                    await self.messages.put(m)
        except websockets.ConnectionClosed:
            pass

    def on_state(self, m):
        self.state = m
        self.states += 1
        self.frames.append((m["seq"], m["time"], m["stamp"]))

    async def send(self, msg):
        await self.ws.send(msg if isinstance(msg, (str, bytes)) else json.dumps(msg))

    async def next(self, pred=lambda m: True, timeout=5.0):
        for i, m in enumerate(self.backlog):
            if pred(m):
                return self.backlog.pop(i)
        end = time.time() + timeout
        while True:
            left = end - time.time()
            if left <= 0:
                raise AssertionError("timed out waiting for a message")
            m = await asyncio.wait_for(self.messages.get(), left)
            if pred(m):
                return m
            self.backlog.append(m)

    async def reply(self, id_, timeout=5.0):
        return await self.next(lambda m: m.get("type") in ("ack", "error") and m.get("id") == id_, timeout)

    async def call(self, msg, timeout=5.0):
        await self.send(msg)
        return await self.reply(msg.get("id"), timeout)

    async def event(self, name, timeout=5.0):
        return await self.next(lambda m: m.get("type") == "event" and m.get("event") == name, timeout)

    async def fresh_state(self, timeout=5.0):
        n = self.states
        end = time.time() + timeout
        while self.states <= n + 1:
            if time.time() > end:
                raise AssertionError("no state frames")
            await asyncio.sleep(0.01)
        return self.state

    async def frames_after(self, n0, count, timeout=30.0):
        """The state frames after the first n0 received, once there are `count` of them."""
        end = time.time() + timeout
        while len(self.frames) < n0 + count:
            if time.time() > end:
                raise AssertionError(f"only {len(self.frames) - n0} of {count} state frames in {timeout} s")
            await asyncio.sleep(0.02)
        return self.frames[n0:n0 + count]

    async def close(self):
        await self.ws.close()
        if self.task:
            await self.task


class ServerTest(unittest.TestCase):
    args = ()

    def setUp(self):
        self.server = Server(*self.args)

    def tearDown(self):
        code = self.server.stop()
        self.assertEqual(code, 0, "".join(self.server.log))

    def run_async(self, coro):
        asyncio.run(asyncio.wait_for(coro, 120))

    async def operator(self):
        c = await Client.connect(self.server)
        a = await c.call({"type": "take_operator", "id": "op"})
        self.assertEqual(a["type"], "ack", a)
        return c

    async def keepalive(self, c, seconds):
        end = time.time() + seconds
        while time.time() < end:
            await c.send({"type": "heartbeat"})
            await asyncio.sleep(0.05)


class HttpTest(ServerTest):
    def test_endpoints(self):
        status, ctype, body = self.server.get("/healthz")
        self.assertEqual(status, 200)
        self.assertEqual(json.loads(body)["status"], "ok")
        status, ctype, body = self.server.get("/api/model")
        self.assertEqual(status, 200)
        self.assertEqual(ctype, "application/json")
        model = json.loads(body)
        self.assertEqual(model["robot"], "reemh")
        self.assertEqual(len(model["joints"]), 18)
        self.assertIn("lower", model["joints"][0])
        self.assertEqual(len(model["capsules"]), 9)
        self.assertTrue({"name", "link", "a", "b", "radius"} <= set(model["capsules"][0]))
        self.assertEqual(len(model["pairs"]), 101)
        self.assertTrue({"d_s", "d_i", "epsilon", "enabled"} <= set(model["pairs"][0]))
        self.assertEqual([t["name"] for level in model["stack"] for t in level],
                         ["joint_limits", "collision", "skeleton", "left_wrist", "right_wrist", "posture"])
        time.sleep(0.2)
        status, _, body = self.server.get("/api/state")
        self.assertEqual(status, 200)
        state = json.loads(body)
        self.assertEqual(state["type"], "state")
        self.assertEqual(len(state["q"]), 18)
        status, ctype, body = self.server.get("/metrics")
        self.assertEqual(status, 200)
        self.assertTrue(ctype.startswith("text/plain"))
        text = body.decode()
        for name in ["capstack_tick_rate_hz", "capstack_tick_seconds_bucket", "capstack_solve_seconds_bucket",
                     "capstack_overruns_total", "capstack_clients", "capstack_state_frames_sent_total",
                     "capstack_state_frames_dropped_total", "capstack_commands_accepted_total",
                     "capstack_commands_rejected_total"]:
            self.assertIn(name, text)
        # The loop's wake-up diagnostics observe every tick (the scrape is not atomic: a tick or two apart).
        values = {line.split()[0]: float(line.split()[1]) for line in text.splitlines() if line and not line.startswith("#")}
        ticks = values["capstack_ticks_total"]
        self.assertGreater(ticks, 0)
        observed = ["capstack_loop_jitter_seconds_count", "capstack_loop_spin_gap_seconds_count"]
        if os.path.exists("/proc/thread-self/schedstat"):  # the run-queue wait needs the kernel's schedstat
            observed.append("capstack_loop_runqueue_wait_seconds_count")
        for name in observed:
            self.assertLessEqual(abs(values[name] - ticks), 3, name)

    def test_static_files_and_traversal(self):
        status, ctype, body = self.server.get("/")
        self.assertEqual(status, 200)
        self.assertTrue(ctype.startswith("text/html"))
        for path in ["/../CMakeLists.txt", "/%2e%2e/CMakeLists.txt", "/..%2fCMakeLists.txt", "/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
                     "/nonexistent.js", "/api/nothing", "/a\\..\\b"]:
            status, _, _ = self.server.get(path)
            self.assertEqual(status, 404, path)
        status, _, _ = self.server.get("/healthz", method="POST")
        self.assertEqual(status, 405)


class StaticTest(unittest.TestCase):
    def test_mime_types(self):
        import tempfile
        with tempfile.TemporaryDirectory() as root:
            for name, content in [("index.html", "<html></html>"), ("app.js", "1"), ("style.css", "a{}"), ("m.json", "{}"),
                                  ("i.svg", "<svg/>"), ("i.png", "x")]:
                with open(os.path.join(root, name), "w") as f:
                    f.write(content)
            os.symlink("/etc", os.path.join(root, "escape"))
            server = Server("--web-root", root)
            try:
                expect = {"/": "text/html", "/index.html": "text/html", "/app.js": "text/javascript", "/style.css": "text/css",
                          "/m.json": "application/json", "/i.svg": "image/svg+xml", "/i.png": "image/png",
                          "/app.js?v=3": "text/javascript"}
                for path, mime in expect.items():
                    status, ctype, _ = server.get(path)
                    self.assertEqual(status, 200, path)
                    self.assertTrue(ctype.startswith(mime), (path, ctype))
                self.assertEqual(server.get("/escape/passwd")[0], 404)
            finally:
                self.assertEqual(server.stop(), 0)


class HelloTest(ServerTest):
    def test_hello_and_state_stream(self):
        async def body():
            c = await Client.connect(self.server)
            h = c.hello
            self.assertEqual(h["type"], "hello")
            self.assertEqual(h["protocol"], 1)
            self.assertEqual(h["role"], "observer")
            self.assertGreater(h["session"], 0)
            self.assertEqual(h["model"]["joints"], 18)
            # The stream rate, from the frames' own clocks (no wall-clock timing in the test):
            # frames are published on a 60 Hz schedule, so a run of n spans about (n - 1) / 60 s
            # of server time (less the first frame's lateness and tick, allowed up to 0.1 s), and
            # every seq is new.
            frames = await c.frames_after(len(c.frames), 30)
            seqs = [f[0] for f in frames]
            self.assertEqual(seqs, sorted(set(seqs)))
            span = frames[-1][2] - frames[0][2]
            self.assertLessEqual(len(frames) - 1, 60 * span + 6, f"{len(frames)} frames in {span:.3f} s")
            s = c.state
            for key in ["seq", "tick", "time", "stamp", "q", "qdot", "capsules", "pairs", "objects", "targets", "levels", "timing"]:
                self.assertIn(key, s)
            self.assertEqual(len(s["capsules"]), 9)
            self.assertEqual(len(s["capsules"][0]), 7)
            self.assertEqual(len(s["levels"]), 6)
            self.assertIn("left_wrist", s["targets"])
            self.assertTrue(all({"i", "name", "d", "a", "b", "active"} <= set(p) for p in s["pairs"]))
            # Subscribe at a lower rate: consecutive frames are then at least 1/10 s - 1/60 s
            # (one stream period of phase) - one tick apart in control time. Up to 3 frames
            # offered before the subscription changed may still arrive after the ack.
            a = await c.call({"type": "subscribe", "id": 1, "rate": 10})
            self.assertEqual(a["type"], "ack")
            frames = (await c.frames_after(len(c.frames), 3 + 6))[3:]
            gaps = [b[1] - a[1] for a, b in zip(frames, frames[1:])]
            self.assertGreaterEqual(min(gaps), 0.1 - 1 / 60 - 0.002 - 1e-6, gaps)
            # Events only: at most those few stragglers, then nothing.
            a = await c.call({"type": "subscribe", "id": 2, "state": False})
            self.assertEqual(a["type"], "ack")
            n0 = c.states
            await asyncio.sleep(1.5)
            self.assertLessEqual(c.states - n0, 3)
            a = await c.call({"type": "subscribe", "id": 3, "rate": 1000})
            self.assertEqual(a["code"], "out_of_range")
            await c.close()
        self.run_async(body())

    def test_several_clients(self):
        async def body():
            clients = [await Client.connect(self.server) for _ in range(5)]
            self.assertEqual(len({c.hello["session"] for c in clients}), 5)
            await asyncio.sleep(0.5)
            self.assertTrue(all(c.states > 10 for c in clients))
            op = clients[0]
            await op.call({"type": "take_operator", "id": 1})
            await op.call({"type": "push_task", "id": 2, "task": {"name": "look", "type": "gaze", "link": "head_2_link"}})
            for c in clients[1:]:
                e = await c.event("task_pushed")
                self.assertEqual(e["task"], "look")
            for c in clients:
                await c.close()
        self.run_async(body())


class CommandsTest(ServerTest):
    def test_set_targets_moves_the_wrist(self):
        async def body():
            c = await self.operator()
            target = [0.35, 0.25, 1.0]
            for i in range(40):
                a = await c.call({"type": "set_targets", "id": i, "targets": {"left_wrist": {"position": target}}})
                self.assertEqual(a["type"], "ack", a)
                await asyncio.sleep(0.025)
            s = await c.fresh_state()
            self.assertEqual(s["targets"]["left_wrist"]["position"], target)
            cur = s["targets"]["left_wrist"]["current"]
            self.assertLess(sum((a - b) ** 2 for a, b in zip(cur, target)) ** 0.5, 0.05)
            # Several targets at once; all or nothing on failure.
            a = await c.call({"type": "set_targets", "id": "two", "targets": {
                "left_wrist": {"position": [0.3, 0.2, 1.0]}, "right_wrist": {"position": [0.3, -0.2, 1.0]}}})
            self.assertEqual(a["tasks"], 2)
            a = await c.call({"type": "set_targets", "id": "bad", "targets": {
                "left_wrist": {"position": [0.1, 0.1, 0.1]}, "nope": {"position": [0, 0, 0]}}})
            self.assertEqual(a["code"], "unknown_task")
            a = await c.call({"type": "set_targets", "id": "kind", "targets": {"posture": {"position": [0, 0, 0]}}})
            self.assertEqual(a["code"], "invalid_field")
            a = await c.call({"type": "set_targets", "id": "orient", "targets": {"left_wrist": {"orientation": [0, 0, 0, 1]}}})
            self.assertEqual(a["type"], "error")
            s = await c.fresh_state()
            self.assertEqual(s["targets"]["left_wrist"]["position"], [0.3, 0.2, 1.0])
            await c.close()
        self.run_async(body())

    def test_heartbeat_estop_reset_joint_positions(self):
        async def body():
            c = await self.operator()
            self.assertEqual((await c.call({"type": "heartbeat", "id": 1}))["type"], "ack")
            a = await c.call({"type": "set_joint_positions", "id": 2, "positions": {"torso_1_joint": 0.2}})
            self.assertEqual(a["type"], "ack", a)
            s = await c.fresh_state()
            model = json.loads(self.server.get("/api/model")[2])
            idx = [j["name"] for j in model["joints"]].index("torso_1_joint")
            self.assertAlmostEqual(s["q"][idx], 0.2, delta=0.05)
            a = await c.call({"type": "set_joint_positions", "id": 3, "positions": [0.0] * 3})
            self.assertEqual(a["code"], "invalid_field")
            a = await c.call({"type": "set_joint_positions", "id": 4, "positions": {"no_joint": 0.0}})
            self.assertEqual(a["code"], "invalid_field")
            self.assertEqual((await c.call({"type": "reset", "id": 5}))["type"], "ack")
            s = await c.fresh_state()
            for q, h in zip(s["q"], model["home"]):
                self.assertAlmostEqual(q, h, delta=0.02)
            self.assertEqual((await c.call({"type": "skeleton_frame", "id": 6}))["code"], "invalid_field")
            await c.send(b"\x89PNG binary")  # not [uint32 header length][header][image] (tests/api/test_markers.py)
            e = await c.next(lambda m: m.get("type") == "error")
            self.assertEqual(e["code"], "invalid_message")
            await c.close()
        self.run_async(body())


class StackTest(ServerTest):
    def test_stack_edits(self):
        async def body():
            c = await self.operator()
            spec = {"name": "grab", "type": "position", "link": "arm_right_tool_link", "gain": 5}
            a = await c.call({"type": "push_task", "id": 1, "task": spec})
            self.assertEqual(a["level"], 6)
            self.assertEqual(a["stack"][6][0]["name"], "grab")
            e = await c.event("task_pushed")
            self.assertEqual(e["task"], "grab")
            self.assertEqual((await c.call({"type": "push_task", "id": 2, "task": spec}))["code"], "invalid_argument")
            a = await c.call({"type": "push_task", "id": 3, "task": {"name": "x", "type": "position", "link": "nolink"}})
            self.assertEqual(a["code"], "invalid_argument")
            self.assertIn("nolink", a["message"])
            a = await c.call({"type": "insert_task", "id": 4, "level": 2, "task": {"name": "look", "type": "gaze", "link": "head_2_link"}})
            self.assertEqual(a["level"], 2)
            a = await c.call({"type": "insert_task", "id": 5, "level": 99, "task": {"name": "y", "type": "posture"}})
            self.assertEqual(a["code"], "out_of_range")
            a = await c.call({"type": "move_task", "id": 6, "name": "grab", "level": 4, "share": True})
            self.assertEqual(a["level"], 4)
            self.assertEqual((await c.call({"type": "move_task", "id": 7, "name": "nope", "level": 1}))["code"], "unknown_task")
            a = await c.call({"type": "update_task", "id": 8, "name": "left_wrist", "params": {"gain": 8, "damping": 0.01}})
            self.assertEqual(a["task"]["gain"], 8)
            a = await c.call({"type": "update_task", "id": 9, "name": "left_wrist", "params": {"gain": -1}})
            self.assertEqual(a["code"], "invalid_argument")
            a = await c.call({"type": "set_targets", "id": 10, "targets": {"look": {"point": [1.0, 0.0, 1.5]}}})
            self.assertEqual(a["type"], "ack", a)
            a = await c.call({"type": "remove_task", "id": 11, "name": "look"})
            self.assertEqual(a["task"], "look")
            self.assertEqual((await c.call({"type": "remove_task", "id": 12, "name": "look"}))["code"], "unknown_task")
            a = await c.call({"type": "pop_task", "id": 13})
            self.assertEqual(a["task"], "posture")
            s = await c.fresh_state()
            names = [t["name"] for level in s["levels"] for t in level["tasks"]]
            self.assertEqual(names, ["joint_limits", "collision", "skeleton", "left_wrist", "grab", "right_wrist"])
            model = json.loads(self.server.get("/api/model")[2])
            self.assertEqual([t["name"] for level in model["stack"] for t in level], names)
            await c.close()
        self.run_async(body())


class StrictFieldsTest(ServerTest):
    """Every command refuses fields it does not take, naming them; a no-op update changes nothing."""

    def model(self):
        return json.loads(self.server.get("/api/model")[2])

    async def command_types(self, c):
        """The command types the parser knows, from its own unknown_type message."""
        a = await c.call({"type": "no_such_command", "id": "types"})
        self.assertEqual(a["code"], "unknown_type", a)
        m = re.search(r"\(known: ([a-z_, ]+)\)", a["message"])
        self.assertIsNotNone(m, a)
        return m.group(1).split(", ")

    def test_every_command_refuses_an_unknown_top_level_field(self):
        async def body():
            c = await self.operator()
            types = await self.command_types(c)
            self.assertGreaterEqual(len(types), 24, types)
            for t in ("subscribe", "heartbeat", "push_task", "pop_task", "update_task", "set_targets", "skeleton_frame"):
                self.assertIn(t, types)
            before = self.model()
            for t in types:
                a = await c.call({"type": t, "id": "u-" + t, "bogus_field": 1})
                self.assertEqual(a["type"], "error", (t, a))
                self.assertEqual(a["code"], "invalid_field", (t, a))
                self.assertIn("bogus_field: unknown field", a["message"], (t, a))
            # Nothing happened: the operator still holds the role, the stack and the version are as before.
            self.assertEqual((await c.call({"type": "heartbeat", "id": "still-op"}))["type"], "ack")
            after = self.model()
            self.assertEqual(before["version"], after["version"])
            self.assertEqual(before["stack"], after["stack"])
            await c.close()
        self.run_async(body())

    def test_nested_unknown_fields_and_pop_with_a_name(self):
        async def body():
            c = await self.operator()
            before = self.model()
            cases = [
                ({"type": "update_task", "name": "left_wrist", "params": {"gian": 50}}, "params.gian: unknown field"),
                ({"type": "update_task", "name": "left_wrist", "params": {"gain": 3, "target": {"positon": [0.3, 0.2, 1.0]}}},
                 "params.target.positon: unknown field"),
                ({"type": "update_task", "name": "left_wrist", "params": {"link": "arm_right_tool_link"}}, "params.link: unknown field"),
                ({"type": "push_task", "task": {"name": "grab", "type": "position", "link": "arm_right_tool_link", "gian": 5}},
                 "task 'grab'.gian: unknown field"),
                ({"type": "push_task", "task": {"name": "grab", "type": "position", "link": "arm_right_tool_link",
                                                "target": {"positon": [0.3, -0.2, 1.0]}}},
                 "task 'grab'.target.positon: unknown field"),
                ({"type": "insert_task", "level": 2, "task": {"name": "look", "type": "gaze", "link": "head_2_link", "axes": [1, 0, 0]}},
                 "task 'look'.axes: unknown field"),
                ({"type": "update_pair", "a": "torso", "b": "arm_left_4", "params": {"d_z": 0.1}}, "params.d_z: unknown field"),
                ({"type": "set_object", "name": "o", "position": [1, 0, 1], "shape": {"type": "sphere", "radius": 0.1, "radios": 1}},
                 "shape.radios: unknown field"),
            ]
            for i, (msg, text) in enumerate(cases):
                a = await c.call({**msg, "id": i})
                self.assertEqual(a["type"], "error", (msg, a))
                self.assertIn(text, a["message"], (msg, a))
            a = await c.call({"type": "pop_task", "id": "pop", "name": "left_wrist"})
            self.assertEqual((a["code"], a["message"].split(" (")[0]), ("invalid_field", "name: unknown field"), a)
            await asyncio.sleep(0.2)
            after = self.model()
            self.assertEqual(before["version"], after["version"])
            self.assertEqual(before["stack"], after["stack"])
            self.assertEqual(before["pairs"], after["pairs"])
            self.assertEqual((await c.call({"type": "pop_task", "id": "pop2"}))["task"], "posture")
            await c.close()
        self.run_async(body())

    def test_a_no_op_update_keeps_the_model_version(self):
        async def body():
            c = await self.operator()
            m0 = self.model()
            left = [t for level in m0["stack"] for t in level if t["name"] == "left_wrist"][0]
            params = {"gain": left["gain"], "damping": left["damping"], "target": left["target"]}
            a = await c.call({"type": "update_task", "id": "same", "name": "left_wrist", "params": params})
            self.assertEqual(a["type"], "ack", a)
            self.assertEqual(a["task"]["gain"], left["gain"])
            await asyncio.sleep(0.3)
            self.assertEqual(self.model()["version"], m0["version"], "a no-op update bumped the version")
            self.assertFalse([m for m in c.backlog + list(c.messages._queue) if m.get("event") == "task_updated"])
            a = await c.call({"type": "update_task", "id": "real", "name": "left_wrist", "params": {"gain": left["gain"] + 1}})
            self.assertEqual(a["type"], "ack", a)
            self.assertEqual((await c.event("task_updated"))["task"], "left_wrist")
            end = time.time() + 5
            while self.model()["version"] == m0["version"] and time.time() < end:
                await asyncio.sleep(0.05)
            self.assertGreater(self.model()["version"], m0["version"])
            await c.close()
        self.run_async(body())


class PairsTest(ServerTest):
    def test_pairs(self):
        async def body():
            c = await self.operator()
            a = await c.call({"type": "update_pair", "id": 1, "a": "arm_left_7", "b": "arm_right_7",
                              "params": {"d_s": 0.05, "d_i": 0.2, "epsilon": 0.4}})
            self.assertEqual(a["type"], "ack", a)
            self.assertEqual(a["d_s"], 0.05)
            e = await c.event("pair_updated")
            self.assertEqual(e["pair"], a["pair"])
            a2 = await c.call({"type": "update_pair", "id": 2, "a": "arm_left_7", "b": "arm_right_7", "params": {"d_s": 0.3, "d_i": 0.2}})
            self.assertEqual(a2["code"], "invalid_argument")
            self.assertEqual((await c.call({"type": "disable_pair", "id": 3, "a": "arm_right_7", "b": "arm_left_7"}))["enabled"], False)
            self.assertEqual((await c.call({"type": "enable_pair", "id": 4, "a": "arm_left_7", "b": "arm_right_7"}))["enabled"], True)
            self.assertEqual((await c.call({"type": "disable_pair", "id": 5, "a": "arm_left_7", "b": "nope"}))["code"], "unknown_pair")
            model = json.loads(self.server.get("/api/model")[2])
            p = model["pairs"][a["pair"]]
            self.assertEqual((p["d_s"], p["d_i"], p["epsilon"], p["enabled"]), (0.05, 0.2, 0.4, True))
            # Drive the hands together: some pair must become active, and the distance stays above d_s.
            active = False
            min_margin = 1.0
            for i in range(60):
                await c.send({"type": "set_targets", "targets": {"left_wrist": {"position": [0.35, -0.05, 1.0]},
                                                                 "right_wrist": {"position": [0.35, 0.05, 1.0]}}})
                await asyncio.sleep(0.03)
                s = c.state
                for q in s["pairs"]:
                    active = active or q["active"]
                    if q["i"] == a["pair"]:
                        min_margin = min(min_margin, q["d"] - 0.05)
            self.assertTrue(active)
            self.assertGreater(min_margin, -0.005)
            await c.close()
        self.run_async(body())


class ObjectsTest(ServerTest):
    def test_objects(self):
        async def body():
            c = await self.operator()
            a = await c.call({"type": "set_object", "id": 1, "name": "ball", "position": [0.5, 0.0, 1.1],
                              "velocity": [0, 0, 0], "shape": {"type": "sphere", "radius": 0.08}, "ttl": 0.3})
            self.assertEqual(a["type"], "ack", a)
            e = await c.event("object_appeared")
            self.assertEqual(e["object"], "ball")
            s = await c.fresh_state()
            self.assertEqual([o["name"] for o in s["objects"]], ["ball"])
            self.assertEqual(s["objects"][0]["shape"], {"type": "sphere", "radius": 0.08})
            e = await c.event("object_stale", timeout=3)
            self.assertEqual(e["object"], "ball")
            s = await c.fresh_state()
            self.assertTrue(s["objects"][0]["stale"])
            a = await c.call({"type": "set_object", "id": 2, "name": "box", "position": [0.5, 0.3, 1.1],
                              "orientation": [0, 0, 0, 1], "shape": {"type": "box", "size": [0.1, 0.1, 0.1]}})
            self.assertEqual(a["type"], "ack")
            a = await c.call({"type": "set_object", "id": 3, "name": "bad", "position": [0, 0, 0], "shape": {"type": "cube"}})
            self.assertEqual(a["code"], "invalid_argument")
            a = await c.call({"type": "set_object", "id": 4, "name": "bad", "position": [0, 0, 0], "shape": {"type": "sphere", "radius": -1}})
            self.assertEqual(a["type"], "error")
            for i in range(6):
                await c.call({"type": "set_object", "id": 10 + i, "name": f"o{i}", "position": [2, 2, i]})
            a = await c.call({"type": "set_object", "id": 20, "name": "full", "position": [2, 2, 2]})
            self.assertEqual(a["code"], "invalid_argument")
            self.assertEqual((await c.call({"type": "remove_object", "id": 21, "name": "ball"}))["type"], "ack")
            await c.event("object_removed")
            self.assertEqual((await c.call({"type": "remove_object", "id": 22, "name": "ball"}))["code"], "unknown_object")
            s = await c.fresh_state()
            self.assertNotIn("ball", [o["name"] for o in s["objects"]])
            await c.close()
        self.run_async(body())


class RolesTest(ServerTest):
    args = ("--token", "s3cret", "--lease-timeout", "0.2")

    def test_token_lease_and_watchdog(self):
        async def body():
            a = await Client.connect(self.server)
            b = await Client.connect(self.server)
            self.assertTrue(a.hello["token_required"])
            self.assertEqual((await a.call({"type": "take_operator", "id": 1}))["code"], "bad_token")
            self.assertEqual((await a.call({"type": "take_operator", "id": 2, "token": "wrong"}))["code"], "bad_token")
            self.assertEqual((await b.call({"type": "push_task", "id": 3, "task": {"name": "z", "type": "posture"}}))["code"], "not_operator")
            self.assertEqual((await a.call({"type": "take_operator", "id": 4, "token": "s3cret"}))["role"], "operator")
            keep = asyncio.ensure_future(self.keepalive(a, 0.6))
            self.assertEqual((await b.call({"type": "take_operator", "id": 5, "token": "s3cret"}))["code"], "operator_taken")
            self.assertEqual((await b.call({"type": "heartbeat", "id": 6}))["code"], "not_operator")
            await keep
            s = await a.fresh_state()
            self.assertFalse(s["watchdog"])
            self.assertEqual(s["operator"], a.hello["session"])
            # The lease lapses: the robot holds, every joint velocity zero.
            e = await a.event("watchdog", timeout=2)
            self.assertEqual(e["state"], "lapsed")
            self.assertEqual(e["reason"], "lease_timeout")
            s = await a.fresh_state()
            self.assertTrue(s["watchdog"] and s["held"])
            self.assertTrue(all(v == 0 for v in s["qdot"]))
            # Another client may take over a lapsed lease; targets recover it.
            self.assertEqual((await b.call({"type": "take_operator", "id": 7, "token": "s3cret"}))["role"], "operator")
            e = await b.next(lambda m: m.get("event") == "watchdog" and m.get("state") == "recovered")
            self.assertEqual((await a.call({"type": "heartbeat", "id": 8}))["code"], "not_operator")
            await b.call({"type": "set_targets", "id": 9, "targets": {"left_wrist": {"position": [0.3, 0.3, 1.0], "velocity": [0, 0.1, 0]}}})
            await asyncio.sleep(0.05)
            self.assertFalse((await b.fresh_state())["watchdog"])
            # The operator disconnects: the robot holds.
            await b.close()
            a.backlog.clear()
            e = await a.next(lambda m: m.get("event") == "watchdog" and m.get("state") == "lapsed")
            self.assertIn(e["reason"], ("operator_disconnected", "lease_timeout"))
            self.assertTrue((await a.fresh_state())["held"])
            self.assertEqual((await a.call({"type": "take_operator", "id": 10, "token": "s3cret"}))["type"], "ack")
            self.assertEqual((await a.call({"type": "release_operator", "id": 11}))["role"], "observer")
            await a.close()
        self.run_async(body())


class SafetyTest(ServerTest):
    def test_estop(self):
        async def body():
            op = await self.operator()
            watcher = await Client.connect(self.server)
            keep = asyncio.ensure_future(self.keepalive(op, 3.0))
            # Move, then any client stops the robot.
            for i in range(10):
                await op.send({"type": "set_targets", "targets": {"left_wrist": {"position": [0.4, 0.4 - 0.05 * i, 1.2]}}})
                await asyncio.sleep(0.02)
            self.assertEqual((await watcher.call({"type": "estop", "id": "stop"}))["estop"], True)
            e = await op.event("estop")
            self.assertEqual(e["session"], watcher.hello["session"])
            s = await op.fresh_state()
            self.assertTrue(s["estop"] and s["held"])
            self.assertTrue(all(v == 0 for v in s["qdot"]))
            q0 = s["q"]
            await op.send({"type": "set_targets", "targets": {"left_wrist": {"position": [0.2, 0.1, 0.9]}}})
            await asyncio.sleep(0.3)
            s = await op.fresh_state()
            self.assertEqual(s["q"], q0)
            # Only the operator releases it, explicitly.
            self.assertEqual((await watcher.call({"type": "release_estop", "id": 1}))["code"], "not_operator")
            self.assertEqual((await op.call({"type": "release_estop", "id": 2}))["estop"], False)
            await op.event("estop_released")
            await asyncio.sleep(0.3)
            s = await op.fresh_state()
            self.assertFalse(s["estop"])
            self.assertNotEqual(s["q"], q0)
            keep.cancel()
            await op.close()
            await watcher.close()
        self.run_async(body())


class BackpressureTest(ServerTest):
    def test_stalled_client(self):
        async def body():
            normal = await Client.connect(self.server)
            # A raw TCP client that upgrades and then never reads.
            sock = stalled_client(self.server.port)

            def metrics():
                text = self.server.get("/metrics")[2].decode()
                return {name: int(re.search(rf"^capstack_{name}_total (\d+)", text, re.M).group(1))
                        for name in ("state_frames_published", "state_frames_sent", "state_frames_dropped", "ticks")}

            # Once its socket buffers are full the stalled client's frames are dropped.
            end = time.time() + 30
            while metrics()["state_frames_dropped"] <= 3:
                self.assertLess(time.time(), end, "no frames dropped for the stalled client")
                await asyncio.sleep(0.1)
            m0 = metrics()
            # The others keep streaming.
            await normal.frames_after(len(normal.frames), 30)
            await asyncio.sleep(4.0)
            m1 = metrics()
            self.assertGreater(m1["ticks"], m0["ticks"])
            # Nothing is queued without bound: each frame offered to the two (60 Hz) sessions is
            # sent or dropped; at most a few per session are in flight at either end. A queue
            # would leave about half of them unaccounted for.
            d = {k: m1[k] - m0[k] for k in m0}
            offered = 2 * d["state_frames_published"]
            accounted = d["state_frames_sent"] + d["state_frames_dropped"]
            self.assertGreater(offered, 60)
            self.assertLess(offered - accounted, 0.25 * offered, d)
            sock.close()
            await normal.close()
        self.run_async(body())

    def test_slow_reader_with_events_is_closed(self):
        async def body():
            op = await self.operator()
            # The operator takes only its acks, and waits for each batch's: on a loaded machine its
            # own queue must not be the one that overflows.
            a = await op.call({"type": "subscribe", "id": "quiet", "state": False, "events": False})
            self.assertEqual(a["type"], "ack", a)
            sock = stalled_client(self.server.port)
            await asyncio.sleep(1.0)
            # Lots of events: the stalled client's never-dropped queue overflows and it is closed. The gain
            # alternates: an update to the current value is a no-op without an event.
            for i in range(400):
                await op.send({"type": "update_task", "id": i, "name": "left_wrist", "params": {"gain": 10 + i % 2}})
                if i % 50 == 49:
                    await op.reply(i, timeout=30)
            closed = 0
            for _ in range(50):
                text = self.server.get("/metrics")[2].decode()
                closed = int(re.search(r"^capstack_clients_closed_slow_total (\d+)", text, re.M).group(1))
                if closed:
                    break
                await asyncio.sleep(0.1)
            self.assertGreaterEqual(closed, 1)
            # The operator is unaffected.
            self.assertEqual((await op.call({"type": "heartbeat", "id": "after"}))["type"], "ack")
            sock.close()
            await op.close()
        self.run_async(body())


class BadInputTest(ServerTest):
    # The flood below answers 1500 commands in a burst; a deeper reply queue keeps a loaded
    # machine's scheduling hiccups from closing the flooding client as too slow.
    args = ("--max-message-bytes", "4096", "--max-commands-per-second", "200", "--max-queued-messages", "4096")

    def test_bad_messages(self):
        async def body():
            c = await self.operator()
            before = json.loads(self.server.get("/api/model")[2])
            cases = [
                ("{not json", "parse_error"),
                ("[1, 2]", "invalid_message"),
                ("42", "invalid_message"),
                ('{"id": 1}', "invalid_message"),
                ('{"type": 5}', "invalid_message"),
                ('{"type": "fly"}', "unknown_type"),
                ('{"type": "set_targets", "targets": {"left_wrist": {"position": [1, "NaN", 0]}}}', "invalid_field"),
                ('{"type": "set_targets", "targets": {"left_wrist": {"position": [1e400, 0, 0]}}}', "out_of_range"),
                ('{"type": "set_targets", "targets": {"left_wrist": {"position": [1e300, 0, 0]}}}', "out_of_range"),
                ('{"type": "set_targets", "targets": {"left_wrist": {"position": [NaN, 0, 0]}}}', "parse_error"),
                ('{"type": "set_targets", "targets": {"left_wrist": {"position": [Infinity, 0, 0]}}}', "parse_error"),
                ('{"type": "set_targets", "targets": {"left_wrist": {"position": [1, 2]}}}', "invalid_field"),
                ('{"type": "set_targets", "targets": {"left_wrist": {"position": [0,0,1], "colour": 1}}}', "invalid_field"),
                ('{"type": "set_targets", "targets": []}', "invalid_field"),
                ('{"type": "set_targets", "targets": {"nope": {"position": [0, 0, 1]}}}', "unknown_task"),
                ('{"type": "update_task", "name": "nope", "params": {}}', "unknown_task"),
                ('{"type": "update_task", "name": "left_wrist", "params": {"gain": "high"}}', "invalid_argument"),
                ('{"type": "update_pair", "a": "x", "b": "y", "params": {}}', "unknown_pair"),
                ('{"type": "insert_task", "level": -1, "task": {}}', "out_of_range"),
                ('{"type": "insert_task", "level": 1.5, "task": {}}', "invalid_field"),
                ('{"type": "remove_task", "name": 3}', "invalid_field"),
                ('{"type": "set_object", "name": "o", "position": [0, 0, "1"]}', "invalid_field"),
                ('{"type": "set_object", "name": "o", "position": [0, 0, 1], "orientation": [0, 0, 0, 0]}', "out_of_range"),
                ('{"type": "set_joint_positions", "positions": {"torso_1_joint": true}}', "invalid_field"),
                ('{"type": "heartbeat", "id": {"x": 1}}', "invalid_message"),
                ("[" * 100 + "]" * 100, "too_deep"),
                ('{"type": "subscribe", "rate": -1}', "out_of_range"),
            ]
            for i, (text, code) in enumerate(cases):
                await c.send(text)
                m = await c.next(lambda m: m.get("type") == "error")
                self.assertEqual(m["code"], code, (text, m))
                self.assertTrue(m["message"])
            # id is echoed on errors when readable
            a = await c.call({"type": "set_targets", "id": "x1", "targets": {"left_wrist": {"position": [1, None, 0]}}})
            self.assertEqual(a["code"], "invalid_field")
            # Oversized frame: error, connection stays up.
            await c.send(json.dumps({"type": "heartbeat", "pad": "x" * 5000}))
            m = await c.next(lambda m: m.get("type") == "error")
            self.assertEqual(m["code"], "message_too_large")
            self.assertEqual((await c.call({"type": "heartbeat", "id": "alive"}))["type"], "ack")
            after = json.loads(self.server.get("/api/model")[2])
            self.assertEqual(before["stack"][3][0]["target"], after["stack"][3][0]["target"])
            self.assertEqual(before["pairs"], after["pairs"])
            # Far beyond the hard limit the connection is closed with 1009.
            big = await Client.connect(self.server)
            try:
                await big.send(json.dumps({"type": "heartbeat", "pad": "x" * 100000}))
            except websockets.ConnectionClosed:
                pass
            await big.task
            # 1009 when the close frame gets through; 1006 when the socket closed mid-send.
            self.assertIn(big.ws.close_code, (1009, 1006))
            self.assertEqual((await c.call({"type": "heartbeat", "id": "still"}))["type"], "ack")
            await c.close()
        self.run_async(body())

    def test_flood_and_origin(self):
        async def body():
            c = await self.operator()
            for i in range(1500):
                await c.send({"type": "heartbeat", "id": i})
                if i % 50 == 49:
                    await asyncio.sleep(0.03)  # keep reading replies: a client that does not is closed as too slow
            limited = ok = 0
            for i in range(1500):
                m = await c.next(lambda m: m.get("type") in ("ack", "error"), timeout=10)
                if m.get("code") == "rate_limited":
                    limited += 1
                elif m["type"] == "ack":
                    ok += 1
            self.assertGreater(limited, 100)
            self.assertGreater(ok, 300)
            await asyncio.sleep(1.2)
            self.assertEqual((await c.call({"type": "heartbeat", "id": "after"}))["type"], "ack")
            # Origins: foreign browsers are refused, same-origin and no-Origin clients accepted.
            with self.assertRaises(websockets.InvalidStatusCode) as ctx:
                await websockets.connect(self.server.url(), origin="http://evil.example")
            self.assertEqual(ctx.exception.status_code, 403)
            same = await websockets.connect(self.server.url(), origin=f"http://127.0.0.1:{self.server.port}")
            await same.close()
            await c.close()
        self.run_async(body())


class OriginTest(ServerTest):
    args = ("--allow-origin", "http://dashboard.example:3000")

    def test_allow_list(self):
        async def body():
            ok = await websockets.connect(self.server.url(), origin="http://dashboard.example:3000")
            await ok.close()
            with self.assertRaises(websockets.InvalidStatusCode):
                await websockets.connect(self.server.url(), origin="http://other.example")
        self.run_async(body())


class ShutdownTest(unittest.TestCase):
    def test_sigint_closes_clients(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            server = Server()

            async def body():
                clients = [await Client.connect(server) for _ in range(3)]
                await asyncio.sleep(0.3)
                server.proc.send_signal(sig)
                for c in clients:
                    await asyncio.wait_for(c.task, 10)
                    self.assertEqual(c.ws.close_code, 1001)
                    e = await c.event("shutdown")
                    self.assertEqual(e["type"], "event")
            asyncio.run(body())
            # It exits by itself; stop() now would send a second signal into the shutdown.
            try:
                server.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                pass
            self.assertEqual(server.stop(), 0, "".join(server.log))
            self.assertIn("stopped after", "".join(server.log))


if __name__ == "__main__":
    argv = [sys.argv[0]] + sys.argv[1:]
    unittest.main(argv=argv, verbosity=2)
