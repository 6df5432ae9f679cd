"""``contact-viewer annotate`` as a user starts it: a subprocess serving its page on 127.0.0.1,
its output read as it comes, its JSON API called as the page calls it."""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from typing import Any
from urllib.parse import urlsplit


class Annotate:
    """``contact-viewer annotate BAG --no-browser ...`` with its output read as it comes."""

    def __init__(self, args: list[str], env: dict[str, str], cwd: str | None = None) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "contact_viewer.cli", "annotate", "--no-browser", *args],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, env=env, bufsize=1, cwd=cwd)
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()
        self.url = self.wait_for(r"open (http://\S+)", 60).group(1)
        split = urlsplit(self.url)
        self.base = f"{split.scheme}://{split.netloc}"
        self.token = dict(p.split("=", 1) for p in split.query.split("&"))["token"]
        self.page_id = "test-" + str(os.getpid())

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def wait_for(self, pattern: str, timeout_s: float) -> re.Match[str]:
        """The first output line matching ``pattern`` (seen before or within ``timeout_s``)."""
        for line in self.seen:
            if m := re.search(pattern, line):
                return m
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            if line is None:
                break
            self.seen.append(line)
            if m := re.search(pattern, line):
                return m
        raise AssertionError(f"no line matching {pattern!r}; output: {self.seen}")

    def api(self, what: str, body: dict[str, Any] | None = None, *, page: str | None = None
            ) -> tuple[int, dict[str, Any]]:
        """(HTTP status, JSON answer) of ``GET api/state`` or ``POST api/action``."""
        url = f"{self.base}/{self.token}/api/{what}?page={page or self.page_id}"
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(url, data=data, method="GET" if data is None else "POST",
                                         headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(request, timeout=30) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as err:
            return err.code, json.loads(err.read() or b"{}")

    def wait_phase(self, phase: str, timeout_s: float = 90.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        state: dict[str, Any] = {}
        while time.monotonic() < deadline:
            _, state = self.api("state")
            if state.get("phase") == phase:
                return state
            time.sleep(0.2)
        raise AssertionError(f"the page never reached {phase!r}: {state}")

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> int:
        """Send ``sig``; the exit status (fails the test if it takes over ``timeout_s``)."""
        self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired as err:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"annotate did not stop within {timeout_s} s of {sig}") from err

    def output(self) -> list[str]:
        while True:
            try:
                line = self.lines.get(timeout=1.0)
            except queue.Empty:
                break
            if line is None:
                break
            self.seen.append(line)
        return self.seen
