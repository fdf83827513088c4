"""Headless Chromium screenshots of HTML files, robust to a machine with no network.

Chromium is driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``: it reads commands on its
fd 3 and answers on fd 4, so no port is opened): load the page, wait for its load event, let it draw for
``settle_ms`` of real time, then capture the viewport. Chromium's own ``--screenshot`` with
``--virtual-time-budget`` was used before; here (Chromium 156, Debian 12, AMD EPYC, two training runs beside it)
3 of 8 of its launches on a 5.9 MB replay hung after drawing the page and never wrote the file, while this way
12 of 12 wrote it in 3.9-4.4 s (2026-12-24).
"""

from __future__ import annotations

import base64
import json
import os
import select
import shutil
import signal
import time
from pathlib import Path
from typing import NoReturn

REQUIRE_BROWSER_ENV = "EBEAC_REQUIRE_BROWSER"
"""Set to 1 (``.ci/run`` does) and a missing or hanging chromium fails the browser checks instead of skipping them."""

WIDTH, HEIGHT = 800, 600
NO_CHROMIUM = "chromium not found: install it with `apt-get install chromium` to run the browser checks"


class BrowserHung(Exception):
    """Chromium did not answer within the time given (or closed its pipe)."""


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def skip_or_fail(message: str) -> NoReturn:
    """Skip the calling test with ``message``, or fail it when ``EBEAC_REQUIRE_BROWSER=1``."""
    import pytest

    if os.environ.get(REQUIRE_BROWSER_ENV, "") not in ("", "0"):
        pytest.fail(f"{message} ({REQUIRE_BROWSER_ENV} is set: the browser checks are required)")
    pytest.skip(message)


def screenshot(html: Path, out: Path, settle_ms: int = 2000, timeout_s: float = 40.0, tries: int = 3) -> Path:
    """Screenshot ``html`` (800x600) into ``out``, ``settle_ms`` after its load event.

    Without chromium the calling test is skipped with a one-line reason saying how to install it. Every host name
    resolves to "not found" at once (``--host-resolver-rules``), so a CDN link inside a page fails fast instead
    of waiting on DNS. The browser runs in its own process group, killed when done or after ``timeout_s``, and
    is started again with a fresh profile, up to ``tries`` times; if every try hangs, the calling test is skipped
    with the reason. With ``EBEAC_REQUIRE_BROWSER=1`` both cases fail instead.
    """
    exe = chromium()
    if exe is None:
        skip_or_fail(NO_CHROMIUM)
    reason = ""
    for attempt in range(tries):
        profile = out.parent / f"chromium-profile-{out.stem}-{attempt}"
        try:
            out.write_bytes(capture(exe, html, profile, settle_ms, timeout_s, out.parent / "chromium.log"))
            return out
        except BrowserHung as exc:
            reason = str(exc)
    skip_or_fail(
        f"headless chromium hung {tries} times for {timeout_s:.0f} s on {html.name} (last: {reason}); see {out.parent}"
    )


def capture(exe: str, html: Path, profile: Path, settle_ms: int, timeout_s: float, log_path: Path) -> bytes:
    """One headless chromium: the PNG bytes of ``html``'s viewport, taken ``settle_ms`` after the load event of
    its navigation; :class:`BrowserHung` if the browser takes longer than ``timeout_s`` in all (the settle
    excluded). A navigation chromium reports failed (a missing file) raises ``RuntimeError``."""
    argv = [
        exe,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        f"--user-data-dir={profile}",
        f"--window-size={WIDTH},{HEIGHT}",
        "--remote-debugging-pipe",
        "about:blank",
    ]
    fds: list[int] = []  # every fd opened here, closed on every path
    pid = None
    try:
        log = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        fds.append(log)
        browser_in, to_browser = _pipe_above_4(fds)  # (read end, write end): chromium reads its fd 3 ...
        from_browser, browser_out = _pipe_above_4(fds)  # ... and writes its fd 4
        actions = [
            (os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0),
            (os.POSIX_SPAWN_DUP2, log, 1),
            (os.POSIX_SPAWN_DUP2, log, 2),
            (os.POSIX_SPAWN_DUP2, browser_in, 3),
            (os.POSIX_SPAWN_DUP2, browser_out, 4),
        ]
        # posix_spawn, not a fork with a preexec function: safe in a process with threads (pytest, Ray, Drake)
        pid = os.posix_spawn(exe, argv, os.environ, file_actions=actions, setpgroup=0)
        for fd in (browser_in, browser_out, log):  # the browser's copies; EOF on our read end if it dies
            os.close(fd)
            fds.remove(fd)
        cdp = _Pipe(to_browser, from_browser, time.monotonic() + timeout_s)
        targets = cdp.call("Target.getTargets")["targetInfos"]
        page = next((t for t in targets if t["type"] == "page"), None)
        if page is None:
            raise BrowserHung("chromium has no page to attach to")
        session = cdp.call("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})["sessionId"]
        metrics = {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False}
        cdp.call("Emulation.setDeviceMetricsOverride", metrics, session)
        cdp.call("Page.enable", session=session)
        cdp.call("Page.setLifecycleEventsEnabled", {"enabled": True}, session)
        navigation = cdp.call("Page.navigate", {"url": html.resolve().as_uri()}, session)
        if navigation.get("errorText"):
            raise RuntimeError(f"chromium could not open {html}: {navigation['errorText']}")
        loader = navigation.get("loaderId")
        cdp.wait_event(  # the load event of this navigation, not a late one of about:blank's
            "Page.lifecycleEvent", lambda p: p.get("name") == "load" and p.get("loaderId") == loader
        )
        time.sleep(settle_ms / 1000)
        cdp.deadline += settle_ms / 1000
        return base64.b64decode(cdp.call("Page.captureScreenshot", {"format": "png"}, session)["data"])
    finally:
        for fd in fds:
            os.close(fd)
        if pid is not None:
            try:
                # the browser and its helpers (chromium's crash handler starts its own session and exits by itself)
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:  # already reaped (SIGCHLD ignored)
                pass


def _pipe_above_4(fds: list[int]) -> tuple[int, int]:
    """A pipe (read end, write end), added to ``fds``, whose ends are not fds 0-4, so the spawn's dup2s onto 3
    and 4 never overwrite one of them before it is copied."""
    keep: list[int] = []
    try:
        read, write = os.pipe()
        while min(read, write) <= 4:
            keep += [read, write]
            read, write = os.pipe()
    finally:
        for fd in keep:
            os.close(fd)
    fds += [read, write]
    return read, write  # close-on-exec, as os.pipe makes them: only the spawn's dup2 copies reach the browser


class _Pipe:
    """The DevTools protocol over chromium's pipe: JSON messages, each ended by a NUL byte."""

    def __init__(self, write_fd: int, read_fd: int, deadline: float):
        self.write_fd, self.read_fd, self.deadline = write_fd, read_fd, deadline
        self.pending: list[dict] = []
        self.buffer = b""
        self.last_id = 0

    def call(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self.last_id += 1
        message = {"id": self.last_id, "method": method, "params": params or {}}
        if session is not None:
            message["sessionId"] = session
        try:
            os.write(self.write_fd, json.dumps(message).encode() + b"\0")
        except BrokenPipeError as exc:
            raise BrowserHung(f"chromium closed its pipe before {method}") from exc
        wanted = self.last_id
        reply = self._next(lambda m: m.get("id") == wanted, method)
        if "error" in reply:
            raise RuntimeError(f"chromium refused {method}: {reply['error']}")
        return reply["result"]

    def wait_event(self, method: str, wanted=lambda params: True) -> dict:
        return self._next(lambda m: m.get("method") == method and wanted(m.get("params", {})), method)

    def _next(self, wanted, what: str) -> dict:
        while True:
            for i, message in enumerate(self.pending):
                if wanted(message):
                    return self.pending.pop(i)
            left = self.deadline - time.monotonic()
            if left <= 0 or not select.select([self.read_fd], [], [], left)[0]:
                raise BrowserHung(f"no answer to {what} in time")
            chunk = os.read(self.read_fd, 1 << 20)
            if not chunk:
                raise BrowserHung(f"chromium closed its pipe waiting for {what}")
            *complete, self.buffer = (self.buffer + chunk).split(b"\0")
            self.pending += [json.loads(m) for m in complete]
