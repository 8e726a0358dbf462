"""Headless Chromium driven through the DevTools protocol over a pipe (no websocket, no
browser download): the browser tests of `usdprobe view` open its pages in Debian's chromium.

``--remote-debugging-pipe`` makes Chromium read protocol commands from its fd 3 and write
replies and events to its fd 4, each message JSON ended by a NUL byte. One `Browser` is one
chromium process with a throw-away profile; `Browser.page` opens a tab and attaches to it
(flat sessions), and `Page` keeps every console message and uncaught exception it saw.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CHROMIUM_NAMES = ("chromium", "chromium-browser")
# Software WebGL (SwiftShader) so that the page renders without a GPU or a display.
FLAGS = ("--headless=new", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--no-sandbox", "--disable-gpu-sandbox", "--no-first-run", "--no-default-browser-check",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-extensions", "--mute-audio", "--hide-scrollbars", "--remote-debugging-pipe")


def find_chromium() -> str | None:
    """The chromium executable on PATH (Debian's ``chromium`` package), or None."""
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


class BrowserError(RuntimeError):
    """The browser replied with an error, died, or did not answer in time."""


@dataclass
class ConsoleEntry:
    level: str  # log, info, warning, error, exception (uncaught), ...
    text: str
    source: str = ""


class Browser:
    """A chromium process spoken to over the DevTools pipe."""

    def __init__(self, executable: str, timeout: float = 60.0):
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="usdprobe-chromium-")
        low_read, self._commands = os.pipe()
        self._replies, low_write = os.pipe()
        # The child's ends above 4, so that putting them on 3 and 4 cannot clobber them.
        commands_read = fcntl.fcntl(low_read, fcntl.F_DUPFD_CLOEXEC, 10)
        replies_write = fcntl.fcntl(low_write, fcntl.F_DUPFD_CLOEXEC, 10)
        os.close(low_read)
        os.close(low_write)
        self.log = open(Path(self.profile) / "chromium.log", "wb")  # (closed in close)

        def onto_3_and_4() -> None:  # in the child, before exec: dup2 clears close-on-exec
            os.dup2(commands_read, 3)
            os.dup2(replies_write, 4)

        # close_fds=False: Python's own fds are close-on-exec anyway (PEP 446), and closing
        # would take 3 and 4 too; the originals above 9 close on exec.
        self.process = subprocess.Popen(
            [executable, *FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=self.log, stderr=self.log,
            preexec_fn=onto_3_and_4, close_fds=False)
        for fd in (commands_read, replies_write):
            os.close(fd)
        self._buffer = b""
        self._next_id = 0
        self.events: list[dict] = []
        self.pages: dict[str, Page] = {}

    # -- the protocol ----------------------------------------------------------------------

    def send(self, method: str, session: str | None = None, timeout: float | None = None,
             **params) -> dict:
        """Send one command and wait for its reply (events that arrive meanwhile are kept)."""
        self._next_id += 1
        message: dict = {"id": self._next_id, "method": method, "params": params}
        if session:
            message["sessionId"] = session
        data = json.dumps(message).encode() + b"\0"
        while data:
            written = os.write(self._commands, data)
            data = data[written:]
        deadline = time.monotonic() + (timeout or self.timeout)
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error'].get('message')}")
                return reply.get("result", {})
            self._dispatch(reply)

    def pump(self, seconds: float) -> None:
        """Take the events that arrive within ``seconds``."""
        deadline = time.monotonic() + seconds
        while True:
            try:
                self._dispatch(self._read(deadline))
            except TimeoutError:
                return

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("chromium did not answer in time")
            ready, _, _ = select.select([self._replies], [], [], left)
            if not ready:
                continue
            chunk = os.read(self._replies, 1 << 20)
            if not chunk:
                raise BrowserError(f"chromium closed the pipe (exit {self.process.poll()}); "
                                   f"log: {self.profile}/chromium.log")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def _dispatch(self, event: dict) -> None:
        page = self.pages.get(event.get("sessionId", ""))
        if page is not None:
            page.on_event(event)
        else:
            self.events.append(event)

    # -- pages -----------------------------------------------------------------------------

    def page(self, width: int = 1000, height: int = 700) -> Page:
        """A new tab of ``width`` × ``height`` CSS pixels (device scale 1), attached."""
        target = self.send("Target.createTarget", url="about:blank")["targetId"]
        session = self.send("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        page = Page(self, session, target)
        self.pages[session] = page
        for domain in ("Page", "Runtime", "Log", "Network"):
            page.send(f"{domain}.enable")
        page.send("Emulation.setDeviceMetricsOverride", width=width, height=height,
                  deviceScaleFactor=1, mobile=False)
        return page

    def close(self) -> None:
        try:
            if self.process.poll() is None:
                try:
                    self.send("Browser.close", timeout=10)
                except (BrowserError, TimeoutError, OSError):
                    pass
                try:
                    self.process.wait(10)
                except subprocess.TimeoutExpired:
                    self.process.kill()
                    self.process.wait(10)
        finally:
            for fd in (self._commands, self._replies):
                try:
                    os.close(fd)
                except OSError:
                    pass
            self.log.close()
            shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass
class Page:
    browser: Browser
    session: str
    target: str
    console: list[ConsoleEntry] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)  # every URL the page asked for
    loaded: bool = False

    def send(self, method: str, timeout: float | None = None, **params) -> dict:
        return self.browser.send(method, session=self.session, timeout=timeout, **params)

    def on_event(self, event: dict) -> None:
        method, params = event.get("method"), event.get("params", {})
        if method == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", []))
            self.console.append(ConsoleEntry(params.get("type", "log"), text, "console"))
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            text = details.get("exception", {}).get("description") or details.get("text", "")
            self.console.append(ConsoleEntry("exception", text, "runtime"))
        elif method == "Log.entryAdded":
            entry = params.get("entry", {})
            self.console.append(ConsoleEntry(entry.get("level", "info"), entry.get("text", ""),
                                             entry.get("source", "")))
        elif method == "Network.requestWillBeSent":
            self.requests.append(params.get("request", {}).get("url", ""))
        elif method == "Page.loadEventFired":
            self.loaded = True

    def goto(self, url: str, ready: str | None = None, timeout: float = 60.0) -> float:
        """Open ``url`` and wait until the JavaScript expression ``ready`` is true (else the
        load event); returns the seconds from navigation to ready."""
        start = time.monotonic()
        self.loaded = False
        self.send("Page.navigate", url=url)
        deadline = start + timeout
        while time.monotonic() < deadline:
            if ready is None:
                if self.loaded:
                    return time.monotonic() - start
                self.browser.pump(0.05)
            elif self._ready(ready):
                return time.monotonic() - start
            else:
                self.browser.pump(0.02)
        raise TimeoutError(f"{url}: not ready ({ready or 'load'}) within {timeout:g} s; console: "
                           + "; ".join(f"{e.level}: {e.text}" for e in self.console))

    def _ready(self, expression: str) -> bool:
        try:  # (the page's objects do not exist until its scripts run)
            return bool(self.evaluate(f"Boolean({expression})"))
        except BrowserError:
            return False

    def evaluate(self, expression: str, timeout: float | None = None):
        """The value of ``expression`` (awaited when it is a promise), as JSON gives it."""
        result = self.send("Runtime.evaluate", timeout=timeout, expression=expression,
                           returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            raise BrowserError(f"{expression[:80]}: "
                               f"{details.get('exception', {}).get('description') or details.get('text')}")
        return result.get("result", {}).get("value")

    def screenshot(self, path: str | os.PathLike | None = None) -> np.ndarray:
        """The viewport as (height, width, 3) uint8 sRGB, also saved to ``path`` as PNG."""
        import OpenImageIO as oiio

        data = base64.b64decode(self.send("Page.captureScreenshot", format="png")["data"])
        with tempfile.NamedTemporaryFile(suffix=".png", delete=False) as out:
            out.write(data)
        try:
            image = oiio.ImageBuf(out.name)
            pixels = image.get_pixels(oiio.UINT8)
        finally:
            os.unlink(out.name)
        if path is not None:
            Path(path).write_bytes(data)
        return np.asarray(pixels)[:, :, :3]

    def click(self, x: float, y: float) -> None:
        """A real left click (press and release) at CSS pixel (x, y) of the viewport."""
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            extra = {} if kind == "mouseMoved" else {"button": "left", "clickCount": 1}
            self.send("Input.dispatchMouseEvent", type=kind, x=x, y=y, **extra)

    def close(self) -> None:
        self.browser.pages.pop(self.session, None)
        self.browser.send("Target.closeTarget", targetId=self.target)

    def errors(self) -> list[ConsoleEntry]:
        """Console errors and uncaught exceptions seen so far."""
        self.browser.pump(0.1)
        return [e for e in self.console if e.level in ("error", "exception", "assert")]
