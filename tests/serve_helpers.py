"""`tensegrity-mj serve` in a child process for the tests: start, read the ready line, stop."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
READY_TIMEOUT_S = 240.0  #: set-up (plant, workspace, MPC worker) on a loaded two-core machine
STOP_TIMEOUT_S = 180.0  #: the last step, the metrics and the compressed run file


class Server:
    """`tensegrity-mj serve ARGS` in a child process, its stdout read line by line in a thread."""

    def __init__(self, *args, env=None):
        self.args = ["serve", *map(str, args)]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tensegrity_mj", *self.args],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env if env is not None else dict(os.environ),
        )
        self.lines: queue.Queue = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.stdout: list[str] = []
        self.stderr = ""

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def ready(self, timeout: float = READY_TIMEOUT_S) -> int:
        """Wait for ``listening on udp://127.0.0.1:PORT``; the port."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                break
            self.stdout.append(line)
            if line.startswith("listening on udp://"):
                return int(line.strip().rsplit(":", 1)[1])
        self.kill()
        raise AssertionError(
            f"no ready line from {self.args}: stdout {self.stdout!r}, stderr {self.stderr!r}"
        )

    def stop(self, sig=signal.SIGINT, timeout: float = STOP_TIMEOUT_S) -> int:
        """Send ``sig`` (None: none, wait for the end) and wait; the exit status."""
        if sig is not None and self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def wait(self, timeout: float = STOP_TIMEOUT_S) -> int:
        try:
            self.stderr = (
                self.proc.stderr.read() if self.proc.wait(timeout=timeout) is not None else ""
            )
        except subprocess.TimeoutExpired:
            self.kill()
            raise
        self._reader.join(timeout=10.0)
        while True:
            line = self.lines.get_nowait() if not self.lines.empty() else None
            if line is None:
                break
            self.stdout.append(line)
        return self.proc.returncode

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=30)
        self.stderr = self.proc.stderr.read()


def free_port() -> int:
    """A UDP port on 127.0.0.1 free a moment ago."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def collect_commands(receiver, stop: threading.Event, out: list) -> threading.Thread:
    """A thread reading every command datagram into ``out`` until ``stop`` is set, then quiet."""

    def run():
        while True:
            got = receiver.receive(10_000, timeout=0.5)
            out.extend(got)
            if stop.is_set() and not got:
                return

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th
