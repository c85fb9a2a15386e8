#!/usr/bin/env python3
"""HTTPS/WSS: capstack-server with a self-signed certificate (--tls-self-signed) and with given
files (--tls-cert/--tls-key); clients pin the certificate as their only CA (docs/server.md, "HTTPS").

    CAPSTACK_SERVER=build/release/bin/capstack-server /usr/bin/python3 tests/api/test_tls.py [ClassName]
"""
import asyncio
import hashlib
import http.client
import json
import os
import re
import shutil
import socket
import ssl
import stat
import subprocess
import sys
import tempfile
import time
import unittest

import websockets

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_server import SCENARIO, SERVER  # noqa: E402


class TlsServer:
    """capstack-server on a free port over TLS; the log up to its listening line."""

    def __init__(self, *args):
        self.proc = subprocess.Popen([SERVER, "--port", "0", "--scenario", SCENARIO, *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.log = []
        self.port = None
        deadline = time.time() + 60
        while time.time() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            self.log.append(line)
            m = re.search(r"listening on https://127\.0\.0\.1:(\d+)/ \(WebSocket wss://", line)
            if m:
                self.port = int(m.group(1))
                break
        if self.port is None:
            self.proc.kill()
            raise RuntimeError("server did not start over TLS:\n" + "".join(self.log) + self.proc.stdout.read())
        self.text = "".join(self.log)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.communicate()
        return self.proc.returncode


def pinned(cert_file):
    """A client context trusting exactly this certificate (hostname checked against its SANs)."""
    return ssl.create_default_context(cafile=cert_file)


def https_get(port, path, context):
    c = http.client.HTTPSConnection("127.0.0.1", port, timeout=10, context=context)
    c.request("GET", path)
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, body


def run(coro):
    return asyncio.new_event_loop().run_until_complete(coro)


class TlsSelfSignedTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.state = tempfile.mkdtemp(prefix="capstack-tls-")
        cls.server = TlsServer("--tls-self-signed", "--state-dir", cls.state)
        cls.cert = os.path.join(cls.state, "tls", "cert.pem")
        cls.key = os.path.join(cls.state, "tls", "key.pem")

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()
        shutil.rmtree(cls.state, ignore_errors=True)

    def test_certificate_made_once_with_its_fingerprint_printed(self):
        self.assertIn("created a self-signed certificate " + self.cert, self.server.text)
        with open(self.cert) as f:
            der = ssl.PEM_cert_to_DER_cert(f.read())
        fingerprint = ":".join(f"{b:02X}" for b in hashlib.sha256(der).digest())
        self.assertIn("TLS certificate SHA-256 fingerprint: " + fingerprint, self.server.text)
        self.assertEqual(stat.S_IMODE(os.stat(self.key).st_mode), 0o600, "the key is readable by its owner only")
        # A second server with the same state directory reuses the pair.
        again = TlsServer("--tls-self-signed", "--state-dir", self.state)
        try:
            self.assertIn("reusing the self-signed certificate " + self.cert, again.text)
            self.assertIn(fingerprint, again.text)
            status, _ = https_get(again.port, "/healthz", pinned(self.cert))
            self.assertEqual(status, 200)
        finally:
            self.assertEqual(again.stop(), 0)

    def test_https_healthz_and_dashboard_with_the_certificate_pinned(self):
        status, body = https_get(self.server.port, "/healthz", pinned(self.cert))
        self.assertEqual(status, 200)
        self.assertEqual(json.loads(body)["status"], "ok")
        status, body = https_get(self.server.port, "/api/model", pinned(self.cert))
        self.assertEqual(status, 200)
        self.assertIn("capsules", json.loads(body))
        # Without the pin the certificate is not trusted: the client refuses it.
        with self.assertRaises(ssl.SSLCertVerificationError):
            https_get(self.server.port, "/healthz", ssl.create_default_context())

    def test_wss_state_stream_and_commands(self):
        async def go():
            async with websockets.connect(f"wss://127.0.0.1:{self.server.port}/ws", ssl=pinned(self.cert),
                                          max_size=None) as ws:
                hello = json.loads(await ws.recv())
                self.assertEqual(hello["type"], "hello")
                states = []
                while len(states) < 5:
                    m = json.loads(await asyncio.wait_for(ws.recv(), 5))
                    if m["type"] == "state":
                        states.append(m)
                self.assertTrue(all(b["seq"] > a["seq"] for a, b in zip(states, states[1:])))
                await ws.send(json.dumps({"type": "take_operator", "id": 1}))
                while True:
                    m = json.loads(await asyncio.wait_for(ws.recv(), 5))
                    if m.get("id") == 1:
                        break
                self.assertEqual(m["type"], "ack", m)
        run(go())

    def test_foxglove_subprotocol_over_wss(self):
        async def go():
            async with websockets.connect(f"wss://127.0.0.1:{self.server.port}/ws", ssl=pinned(self.cert),
                                          subprotocols=["foxglove.websocket.v1"], max_size=None) as ws:
                self.assertEqual(ws.subprotocol, "foxglove.websocket.v1")
                info = json.loads(await asyncio.wait_for(ws.recv(), 5))
                self.assertEqual(info["op"], "serverInfo")
                advertise = json.loads(await asyncio.wait_for(ws.recv(), 5))
                self.assertEqual(advertise["op"], "advertise")
                channel = next(c for c in advertise["channels"] if c["topic"] == "/tf")
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channel["id"]}]}))
                while True:
                    m = await asyncio.wait_for(ws.recv(), 5)
                    if isinstance(m, bytes) and m[0] == 1:  # a message data frame
                        break
                self.assertEqual(int.from_bytes(m[1:5], "little"), 7, "the subscription id")
                self.assertIn("transforms", json.loads(m[13:]))
        run(go())

    def test_plain_http_to_the_tls_port_is_refused_cleanly(self):
        c = http.client.HTTPConnection("127.0.0.1", self.server.port, timeout=10)
        c.request("GET", "/healthz")
        r = c.getresponse()
        self.assertEqual(r.status, 400)
        self.assertIn(b"HTTPS only", r.read())
        c.close()
        # Garbage that is neither HTTP nor TLS: the connection is closed, nothing else happens.
        with socket.create_connection(("127.0.0.1", self.server.port), timeout=10) as s:
            s.sendall(b"\x00\x01\x02 not tls\r\n\r\n")
            s.settimeout(10)
            self.assertIn(s.recv(4096)[:12], (b"", b"HTTP/1.1 400"))
        # A TLS client that does not trust the certificate aborts its handshake; the server stays up.
        with self.assertRaises(ssl.SSLError):
            https_get(self.server.port, "/healthz", ssl.create_default_context())
        status, _ = https_get(self.server.port, "/healthz", pinned(self.cert))
        self.assertEqual(status, 200)
        self.assertIsNone(self.server.proc.poll())


class TlsFilesTest(unittest.TestCase):
    """--tls-cert/--tls-key: given files work; bad ones are a clear startup error."""

    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="capstack-tls-files-")
        # A pair to use as given files: made by the server itself in another state directory.
        first = TlsServer("--tls-self-signed", "--state-dir", os.path.join(cls.dir, "a"))
        first.stop()
        cls.cert = os.path.join(cls.dir, "a", "tls", "cert.pem")
        cls.key = os.path.join(cls.dir, "a", "tls", "key.pem")
        TlsServer("--tls-self-signed", "--state-dir", os.path.join(cls.dir, "b")).stop()
        cls.other_key = os.path.join(cls.dir, "b", "tls", "key.pem")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def start_fails(self, *args):
        p = subprocess.run([SERVER, "--port", "0", "--scenario", SCENARIO, *args], capture_output=True, text=True,
                           timeout=30)
        self.assertNotEqual(p.returncode, 0, p.stdout)
        self.assertNotIn("listening on", p.stdout)
        return p.stderr

    def test_given_files_serve_https(self):
        s = TlsServer("--tls-cert", self.cert, "--tls-key", self.key)
        try:
            self.assertIn("TLS: certificate " + self.cert, s.text)
            status, _ = https_get(s.port, "/healthz", pinned(self.cert))
            self.assertEqual(status, 200)
        finally:
            self.assertEqual(s.stop(), 0)

    def test_bad_certificate_paths_and_files_are_clear_startup_errors(self):
        missing = os.path.join(self.dir, "missing.pem")
        self.assertIn(f"--tls-cert: cannot read '{missing}': no such file",
                      self.start_fails("--tls-cert", missing, "--tls-key", self.key))
        self.assertIn(f"--tls-key: cannot read '{missing}': no such file",
                      self.start_fails("--tls-cert", self.cert, "--tls-key", missing))
        garbage = os.path.join(self.dir, "garbage.pem")
        with open(garbage, "w") as f:
            f.write("not a certificate\n")
        self.assertIn(f"--tls-cert '{garbage}': not a PEM certificate",
                      self.start_fails("--tls-cert", garbage, "--tls-key", self.key))
        self.assertIn("does not match the certificate",
                      self.start_fails("--tls-cert", self.cert, "--tls-key", self.other_key))
        self.assertIn("--tls-cert and --tls-key: give both", self.start_fails("--tls-cert", self.cert))
        self.assertIn("not together with --tls-cert",
                      self.start_fails("--tls-self-signed", "--tls-cert", self.cert, "--tls-key", self.key))


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1] + sys.argv[1:], verbosity=2)
