#!/usr/bin/env python3
"""Fan-out to many viewers (docs/server.md, "Fan-out"): 128 native viewers at the 60 Hz stream rate
and one stalled client; every responsive viewer receives every published state frame (no gap in
its "seq"), and only the stalled client's frames are dropped. No timing is asserted (the speed
goal is capstack-server-bench --viewers, docs/benchmarks.md).

    CAPSTACK_SERVER=build/release/bin/capstack-server python3 tests/api/test_fanout.py [ClassName]
"""
import os
import re
import selectors
import socket
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import Server, stalled_client  # noqa: E402

UPGRADE = (b"GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
           b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n")
STATE = re.compile(rb'^\{"type":"state","stamp":[0-9.]+,"seq":(\d+)')


class Viewer:
    """A raw WebSocket reader (server frames are unmasked): the seq of every state frame."""

    def __init__(self, port):
        self.sock = socket.create_connection(("127.0.0.1", port))
        self.sock.sendall(UPGRADE)
        head = b""
        while not head.endswith(b"\r\n\r\n"):  # byte-wise: no frame bytes swallowed
            c = self.sock.recv(1)
            if not c:
                raise RuntimeError("handshake: connection closed")
            head += c
        if not head.startswith(b"HTTP/1.1 101"):
            raise RuntimeError("handshake refused: " + head.decode(errors="replace"))
        self.sock.setblocking(False)
        self.buf = bytearray()
        self.seqs = []

    def read(self):
        while True:
            try:
                data = self.sock.recv(1 << 20)
            except BlockingIOError:
                break
            if not data:
                raise RuntimeError("viewer closed by the server")
            self.buf += data
        at = 0
        while len(self.buf) - at >= 2:
            size, header = self.buf[at + 1] & 0x7F, 2
            if size == 126:
                if len(self.buf) - at < 4:
                    break
                size, header = int.from_bytes(self.buf[at + 2:at + 4], "big"), 4
            elif size == 127:
                if len(self.buf) - at < 10:
                    break
                size, header = int.from_bytes(self.buf[at + 2:at + 10], "big"), 10
            if len(self.buf) - at < header + size:
                break
            if self.buf[at] & 0x0F == 1:
                m = STATE.match(bytes(self.buf[at + header:at + header + 80]))
                if m:
                    self.seqs.append(int(m.group(1)))
            at += header + size
        del self.buf[:at]


def counters(server):
    text = server.get("/metrics")[2].decode()
    return {name: int(re.search(rf"^capstack_{name}_total (\d+)", text, re.M).group(1))
            for name in ("state_frames_published", "state_frames_dropped", "clients_closed_slow")}


class FanOutTest(unittest.TestCase):
    VIEWERS = 128
    SECONDS = 3.0

    def setUp(self):
        self.server = Server()

    def tearDown(self):
        self.server.stop()

    def test_many_viewers_lose_no_frame(self):
        viewers = [Viewer(self.server.port) for _ in range(self.VIEWERS)]
        stalled = stalled_client(self.server.port)
        sel = selectors.DefaultSelector()
        for v in viewers:
            sel.register(v.sock, selectors.EVENT_READ, v)

        def pump(seconds):
            end = time.time() + seconds
            while time.time() < end:
                for key, _ in sel.select(timeout=0.1):
                    key.data.read()

        # Until the stalled client's socket buffers are full and its frames are being dropped.
        pump(1.0)
        end = time.time() + 20
        while counters(self.server)["state_frames_dropped"] < 3:
            self.assertLess(time.time(), end, "no frames dropped for the stalled client")
            pump(0.2)
        for v in viewers:
            v.seqs.clear()
        m0 = counters(self.server)
        pump(self.SECONDS)
        m1 = counters(self.server)
        pump(0.3)  # the frames published before the second scrape

        published = m1["state_frames_published"] - m0["state_frames_published"]
        self.assertGreater(published, 30, "the stream did not run")
        for i, v in enumerate(viewers):
            self.assertTrue(v.seqs, f"viewer {i} received nothing")
            gaps = [(a, b) for a, b in zip(v.seqs, v.seqs[1:]) if b != a + 1]
            self.assertEqual(gaps, [], f"viewer {i} lost frames (seq before, after)")
            self.assertGreaterEqual(len(v.seqs), published, f"viewer {i}: {len(v.seqs)} frames of {published} published")
        # The stalled client's frames went (one per published frame, at most), nobody was closed.
        self.assertGreater(m1["state_frames_dropped"], m0["state_frames_dropped"])
        self.assertLessEqual(m1["state_frames_dropped"] - m0["state_frames_dropped"], published + 2)
        self.assertEqual(m1["clients_closed_slow"], 0)
        stalled.close()
        for v in viewers:
            v.sock.close()


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0]] + sys.argv[1:], verbosity=2)
