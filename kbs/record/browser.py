"""A screenshot of a web page by headless Chromium, driven over the DevTools protocol.

For the web viewer's test and the README's screenshot: Chromium's own ``--screenshot`` shoots at
the load event, before the viewer's WebAssembly has started, so this waits for the page to draw.
Needs the ``chromium`` program (Debian's package) and ``websockets`` (installed with mujoco).
"""

from __future__ import annotations

import base64
import contextlib
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

#: Seconds one DevTools call may take: a screenshot of a busy software-rendered page is slow.
CALL_TIMEOUT_S = 240.0
#: The Debian program name first, then the usual others.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")


def chromium_path() -> str | None:
    """The Chromium program on PATH, or None."""
    for name in CHROMIUM_NAMES:
        if path := shutil.which(name):
            return path
    return None


def screenshot(
    url: str, out: Path, wait_s: float = 20.0, size: tuple[int, int] = (1600, 900)
) -> dict[str, object]:
    """Load ``url`` in headless Chromium (software WebGL), wait ``wait_s``, save a PNG to ``out``.

    Returns what the page said: its title, whether it has a canvas, and the console errors.
    """
    from websockets.sync.client import connect

    exe = chromium_path()
    if exe is None:
        raise FileNotFoundError("no chromium on PATH (Debian: apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="kbs-chromium-") as profile:
        cmd = [
            exe,
            "--headless=new",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            f"--window-size={size[0]},{size[1]}",
            f"--user-data-dir={profile}",
            "--remote-debugging-port=0",
            "about:blank",
        ]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            port = _devtools_port(Path(profile), proc)
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
                page = next(t for t in json.load(r) if t.get("type") == "page")
            with connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=10) as ws:
                cdp = _Cdp(ws)
                cdp.call("Runtime.enable")
                cdp.call("Page.enable")
                cdp.call("Page.navigate", url=url)
                end = time.monotonic() + wait_s
                while time.monotonic() < end:
                    cdp.pump(min(0.5, end - time.monotonic()))
                info = cdp.call(
                    "Runtime.evaluate",
                    expression="JSON.stringify({title: document.title, "
                    "canvas: document.querySelectorAll('canvas').length})",
                    returnByValue=True,
                )
                said = json.loads(info["result"]["value"])
                shot = cdp.call("Page.captureScreenshot", format="png")
                out.write_bytes(base64.b64decode(shot["data"]))
                return {**said, "errors": cdp.errors}
        finally:
            proc.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=10)
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def _devtools_port(profile: Path, proc: subprocess.Popen[bytes], timeout: float = 30.0) -> int:
    """The port Chromium chose, from the ``DevToolsActivePort`` file in its profile."""
    path = profile / "DevToolsActivePort"
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"chromium exited with code {proc.returncode}")
        with contextlib.suppress(OSError, ValueError, IndexError):
            return int(path.read_text().splitlines()[0])
        time.sleep(0.1)
    raise TimeoutError("chromium did not open its DevTools port")


class _Cdp:
    """Numbered DevTools calls on one websocket, keeping the console errors seen meanwhile."""

    def __init__(self, ws) -> None:
        self.ws, self.next_id = ws, 0
        self.errors: list[str] = []

    def call(self, method: str, **params: object) -> dict:
        """Send one call and wait for its answer (events meanwhile are read and kept)."""
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=CALL_TIMEOUT_S))
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self._event(msg)

    def pump(self, seconds: float) -> None:
        """Read events for ``seconds``."""
        with contextlib.suppress(TimeoutError):
            self._event(json.loads(self.ws.recv(timeout=max(0.01, seconds))))

    def _event(self, msg: dict) -> None:
        if msg.get("method") == "Runtime.exceptionThrown":
            self.errors.append(str(msg["params"]["exceptionDetails"].get("text", "")))
        elif msg.get("method") == "Runtime.consoleAPICalled":
            if msg["params"].get("type") == "error":
                args = msg["params"].get("args", [])
                self.errors.append(" ".join(str(a.get("value", "")) for a in args))
