"""A minimal Chrome DevTools Protocol client: open a page in headless Chromium, wait until
its text holds some labels, read its text and take a screenshot (no browser download)."""

from __future__ import annotations

import base64
import json
import socket
import subprocess
import tempfile
import time
import urllib.request
from contextlib import contextmanager

FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--window-size=1024,768", "--hide-scrollbars",
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Page:
    def __init__(self, ws):
        self._ws = ws
        self._id = 0

    def call(self, method: str, **params) -> dict:
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = json.loads(self._ws.recv(timeout=60))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg["result"]

    def text(self) -> str:
        r = self.call("Runtime.evaluate", expression="document.body ? document.body.innerText : ''",
                      returnByValue=True)
        return r["result"].get("value") or ""

    def wait_for_text(self, labels, deadline_s: float = 90.0) -> str:
        """Poll the page's text until it holds every label (or the deadline passes)."""
        end = time.monotonic() + deadline_s
        while True:
            text = self.text()
            if all(label in text for label in labels) or time.monotonic() > end:
                return text
            time.sleep(0.5)

    def screenshot(self, path) -> None:
        data = self.call("Page.captureScreenshot", format="png")["data"]
        with open(path, "wb") as f:
            f.write(base64.b64decode(data))


@contextmanager
def chromium_page(binary: str, url: str):
    """Headless Chromium showing ``url``, driven over its DevTools websocket."""
    from websockets.sync.client import connect

    port = free_port()
    # Chromium's helper processes may still write to the profile as it is removed.
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        proc = subprocess.Popen([binary, *FLAGS, f"--user-data-dir={profile}",
                                 f"--remote-debugging-port={port}", "about:blank"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            targets = None
            for _ in range(120):  # Chromium needs a moment to open its debugging port
                try:
                    with urllib.request.urlopen(f"http://127.0.0.1:{port}/json") as r:
                        targets = [t for t in json.load(r) if t.get("type") == "page"]
                    if targets:
                        break
                except OSError:
                    pass
                time.sleep(0.5)
            if not targets:
                raise RuntimeError("Chromium did not open its DevTools port")
            with connect(targets[0]["webSocketDebuggerUrl"], max_size=None,
                         open_timeout=30) as ws:
                page = Page(ws)
                page.call("Page.enable")
                page.call("Emulation.setDeviceMetricsOverride", width=1024, height=768,
                          deviceScaleFactor=1, mobile=False)
                page.call("Page.navigate", url=url)
                yield page
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
