"""A headless Chromium driven through the DevTools protocol, for the replay page's tests
and frame-rate benchmark (tests/test_viewer.py, benchmarks/bench_viewer.py).

Standard library only: a minimal WebSocket client (RFC 6455 text frames) speaks the
protocol to one page.  What a test needs: every network request the page makes
(``requests``), console errors and uncaught exceptions (``errors``), evaluating an
expression, waiting real time, a PNG screenshot.  Software WebGL (SwiftShader) is used,
so no GPU is needed.  Not part of the simulator; nothing here runs unless asked.
"""
from __future__ import annotations

import base64
import json
import os
import re
import shutil
import socket
import struct
import subprocess
import tempfile
import time
import urllib.request


def chromium() -> str | None:
    """Path of a Chromium (or Chrome) binary, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        p = shutil.which(name)
        if p:
            return p
    return None


class Browser:
    """``with Browser() as b: b.open(url); b.wait(2); b.eval("1+1"); b.screenshot(path)``."""

    def __init__(self, width: int = 1200, height: int = 800, binary: str | None = None):
        self.binary = binary or chromium()
        if self.binary is None:
            raise RuntimeError("no chromium on this machine")
        self.width, self.height = width, height
        self.requests: list[str] = []
        self.errors: list[str] = []
        self._id = 0
        self._events: list[dict] = []

    # ------------------------------------------------------------------ process
    def __enter__(self):
        self._profile = tempfile.mkdtemp(prefix="mhpsim-chromium-")
        cmd = [self.binary, "--headless", "--no-sandbox", "--remote-debugging-port=0", f"--user-data-dir={self._profile}",
               "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--disable-default-apps", "--disable-extensions", "--disable-background-timer-throttling",
               "--disable-renderer-backgrounding", "--disable-backgrounding-occluded-windows",
               f"--window-size={self.width},{self.height}", "about:blank"]
        self._proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        port = None
        deadline = time.time() + 60
        while time.time() < deadline:
            line = self._proc.stderr.readline()
            if not line and self._proc.poll() is not None:
                break
            m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            if m:
                port = int(m.group(1))
                break
        if port is None:
            self.__exit__(None, None, None)
            raise RuntimeError("chromium did not start its DevTools endpoint")
        pages = []
        while time.time() < deadline and not pages:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json") as r:
                pages = [p for p in json.loads(r.read()) if p.get("type") == "page"]
            if not pages:
                time.sleep(0.1)
        self._connect(pages[0]["webSocketDebuggerUrl"])
        for domain in ("Page", "Runtime", "Network", "Log"):
            self.call(f"{domain}.enable")
        self.call("Emulation.setDeviceMetricsOverride", width=self.width, height=self.height, deviceScaleFactor=1,
                  mobile=False)
        return self

    def __exit__(self, *exc):
        try:
            if getattr(self, "_sock", None):
                self._sock.close()
        finally:
            if getattr(self, "_proc", None) and self._proc.poll() is None:
                self._proc.kill()
                self._proc.wait(timeout=10)
            shutil.rmtree(getattr(self, "_profile", ""), ignore_errors=True)

    # ---------------------------------------------------------------- websocket
    def _connect(self, url: str) -> None:
        m = re.match(r"ws://([^:/]+):(\d+)(/.*)", url)
        host, port, path = m.group(1), int(m.group(2)), m.group(3)
        self._sock = socket.create_connection((host, port), timeout=120)
        key = base64.b64encode(os.urandom(16)).decode()
        self._sock.sendall((f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self._sock.recv(4096)
            if not chunk:
                raise RuntimeError("DevTools handshake failed")
            head += chunk
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise RuntimeError("DevTools handshake refused")
        self._buf = head.split(b"\r\n\r\n", 1)[1]

    def _recv_exact(self, n: int) -> bytes:
        while len(self._buf) < n:
            chunk = self._sock.recv(1 << 20)
            if not chunk:
                raise RuntimeError("DevTools connection closed")
            self._buf += chunk
        out, self._buf = self._buf[:n], self._buf[n:]
        return out

    def _send(self, obj: dict) -> None:
        data = json.dumps(obj).encode()
        n = len(data)
        head = bytes([0x81])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(data))
        self._sock.sendall(head + mask + masked)

    def _recv(self) -> dict:
        message = b""
        while True:
            b0, b1 = self._recv_exact(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._recv_exact(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._recv_exact(8))[0]
            payload = self._recv_exact(n)
            op = b0 & 0x0F
            if op == 0x8:
                raise RuntimeError("DevTools connection closed")
            if op in (0x1, 0x0, 0x2):
                message += payload
                if b0 & 0x80:
                    return json.loads(message)

    def _event(self, ev: dict) -> None:
        method, p = ev.get("method"), ev.get("params", {})
        if method == "Network.requestWillBeSent":
            self.requests.append(p["request"]["url"])
        elif method == "Runtime.exceptionThrown":
            d = p["exceptionDetails"]
            self.errors.append(d.get("exception", {}).get("description") or d.get("text", "exception"))
        elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            self.errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
        elif method == "Log.entryAdded" and p["entry"].get("level") == "error":
            self.errors.append(p["entry"].get("text", ""))
        self._events.append(ev)

    def call(self, method: str, **params):
        self._id += 1
        me = self._id
        self._send({"id": me, "method": method, "params": params})
        while True:
            msg = self._recv()
            if msg.get("id") == me:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self._event(msg)

    # ------------------------------------------------------------------- page
    def open(self, url: str, timeout: float = 60.0) -> None:
        """Navigate and wait for the load event."""
        self._events.clear()
        self.call("Page.navigate", url=url)
        deadline = time.time() + timeout
        while not any(e.get("method") == "Page.loadEventFired" for e in self._events):
            if time.time() > deadline:
                raise RuntimeError(f"{url} did not load in {timeout} s")
            self._event(self._recv())

    def wait(self, seconds: float) -> None:
        """Let the page run for ``seconds`` of real time, collecting its events."""
        end = time.time() + seconds
        while time.time() < end:
            self.call("Runtime.evaluate", expression="0")
            time.sleep(min(0.1, max(0.0, end - time.time())))

    def eval(self, expression: str):
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expression}: {r['exceptionDetails'].get('text')}")
        return r["result"].get("value")

    def screenshot(self, path) -> None:
        data = self.call("Page.captureScreenshot", format="png")["data"]
        with open(path, "wb") as f:
            f.write(base64.b64decode(data))
