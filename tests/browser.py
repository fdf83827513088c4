"""Headless Chromium screenshots of HTML files, robust to a machine with no network."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

REQUIRE_BROWSER_ENV = "EBEAC_REQUIRE_BROWSER"
"""Set to 1 (``.ci/run`` does) and a missing chromium fails the browser checks instead of skipping them."""


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(html: Path, out: Path, budget_ms: int = 8000, timeout_s: float = 40.0, tries: int = 3) -> Path:
    """Screenshot ``html`` (800x600) into ``out``; without chromium the calling test is skipped with a one-line
    reason saying how to install it (failed instead when ``EBEAC_REQUIRE_BROWSER=1``).

    Every host name resolves to "not found" at once (``--host-resolver-rules``): Chromium's virtual time
    stands still while a fetch is pending, so one hanging DNS lookup (a CDN link inside a page) would
    otherwise stall the screenshot forever. Chromium's own ``--timeout`` (``timeout_s`` less 10 s, at least
    half of it) stops a slow page load and screenshots what is drawn. The browser runs in its own process group,
    killed whole after ``timeout_s``, and started again with a fresh profile, up to ``tries`` times; if every try
    hangs, the calling test is skipped (the reason names the page).
    """
    exe = chromium()
    if exe is None:
        import pytest

        message = "chromium not found: install it with `apt-get install chromium` to run the browser checks"
        if os.environ.get(REQUIRE_BROWSER_ENV, "") not in ("", "0"):
            pytest.fail(f"{message} ({REQUIRE_BROWSER_ENV} is set: the browser checks are required)")
        pytest.skip(message)
    for attempt in range(tries):
        returncode = _run_chromium(
            exe, html, out, budget_ms, timeout_s, out.parent / f"chromium-profile-{out.stem}-{attempt}"
        )
        if returncode is not None:
            break
    else:
        # A hung headless browser is an environment failure, not a wrong page. Here (Chromium 156, Debian 12, AMD
        # EPYC, two training runs beside it) 3 of 16 launches on the same 5.9 MB replay hung after drawing the page,
        # before writing the screenshot; the other 13 wrote it in 3-17 s. A fresh-clone suite saw it hang on both
        # of two 60 s tries. If tries are independent, three of 40 s all hang in about one run in 150. Skip with the
        # reason rather than fail the suite; a page that renders wrong still fails the pixel checks.
        import pytest

        pytest.skip(f"headless chromium hung {tries} times for {timeout_s:.0f} s on {html.name}; see {out.parent}")
    if not out.exists():
        raise RuntimeError(f"chromium wrote no screenshot (exit {returncode}); see {out.parent / 'chromium.log'}")
    return out


def _run_chromium(exe: str, html: Path, out: Path, budget_ms: int, timeout_s: float, profile: Path) -> int | None:
    """One headless screenshot: chromium's exit status, or None if it hung for ``timeout_s`` (then killed)."""
    cmd = [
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
        "--window-size=800,600",
        f"--virtual-time-budget={budget_ms}",
        f"--timeout={int(max(timeout_s - 10, timeout_s / 2) * 1000)}",
        f"--screenshot={out}",
        html.resolve().as_uri(),
    ]
    with open(out.parent / "chromium.log", "ab") as log:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True)
        try:
            return proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            return None
        finally:
            try:
                os.killpg(proc.pid, signal.SIGKILL)  # leftover helper processes
            except ProcessLookupError:
                pass
