"""Shared pieces of the service robustness tests: a real uvicorn server on 127.0.0.1 (in a thread, or the
`recovery serve` command as a subprocess), the simulator as a subprocess, and process inspection through
/proc. Every wait is bounded; only processes a test started are signalled, by PID."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path as FilePath

import httpx
import uvicorn

from gcs.core.config import Settings
from gcs.main import create_app

REPO = FilePath(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_until(what: str, timeout_s: float, check, period_s: float = 0.05):
    """check() until it returns something truthy; AssertionError naming `what` after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = check()
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        time.sleep(period_s)


@contextlib.contextmanager
def served(settings: Settings):
    """The app under a real uvicorn server on 127.0.0.1 and a free port, in a thread: yields (base URL, app)."""
    app = create_app(settings)
    port = free_tcp_port()
    server = uvicorn.Server(
        uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", timeout_graceful_shutdown=10)
    )
    thread = threading.Thread(target=server.run, name="uvicorn-under-test", daemon=True)
    thread.start()
    try:
        wait_until("the server to start", 30, lambda: server.started or not thread.is_alive())
        assert thread.is_alive(), "the server stopped while starting (see the log)"
        yield f"http://127.0.0.1:{port}", app
    finally:
        server.should_exit = True
        thread.join(timeout=20)


def client_port(response: httpx.Response) -> int:
    """The local port of the connection a response came on: equal ports, the same keep-alive connection."""
    return response.extensions["network_stream"].get_extra_info("client_addr")[1]


# ---------------------------------------------------------------- processes


def _stat_fields(pid: int) -> list[str] | None:
    try:
        text = FilePath(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    # The command name is in parentheses and may hold spaces: the fields after it are fixed.
    return text[text.rindex(")") + 2 :].split()


def is_alive(pid: int) -> bool:
    """Running or sleeping; a zombie (exited, not yet reaped) counts as gone."""
    fields = _stat_fields(pid)
    return fields is not None and fields[0] not in ("Z", "X")


def children_of(pid: int) -> list[int]:
    children = []
    for entry in FilePath("/proc").iterdir():
        if entry.name.isdigit():
            fields = _stat_fields(int(entry.name))
            if fields is not None and int(fields[1]) == pid and fields[0] not in ("Z", "X"):
                children.append(int(entry.name))
    return sorted(children)


def command_line(pid: int) -> str:
    try:
        return FilePath(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def service_environment(**variables: str) -> dict[str, str]:
    """This process's environment without any RECOVERY_* (a caller's token must not change the test), plus
    `variables`."""
    env = {name: value for name, value in os.environ.items() if not name.startswith("RECOVERY_")}
    env.update(variables)
    return env


class ServiceProcess:
    """`python -m gcs.cli serve` as a subprocess on 127.0.0.1 and a free port, its log in a file."""

    def __init__(self, log_path: FilePath, database: FilePath, mavlink_url: str | None = None, **variables: str):
        self.port = free_tcp_port()
        self.base_url = f"http://127.0.0.1:{self.port}"
        command = [
            sys.executable,
            "-m",
            "gcs.cli",
            "serve",
            "--host",
            "127.0.0.1",
            "--port",
            str(self.port),
            "--database",
            str(database),
        ]
        if mavlink_url:
            command += ["--mavlink", mavlink_url]
        with log_path.open("a") as log:
            self.process = subprocess.Popen(
                command, cwd=REPO, env=service_environment(**variables), stdout=log, stderr=subprocess.STDOUT
            )
        self.pid = self.process.pid

    def wait_ready(self, timeout_s: float = 60.0) -> ServiceProcess:
        def answers():
            assert self.process.poll() is None, "the service exited while starting (see its log)"
            try:
                return httpx.get(self.base_url + "/health", timeout=2.0).status_code == 200
            except httpx.HTTPError:
                return False

        wait_until("the service to answer /health", timeout_s, answers, period_s=0.1)
        return self

    def kill_hard(self) -> None:
        """kill -9: no shutdown code of the service runs."""
        os.kill(self.pid, signal.SIGKILL)
        self.process.wait(timeout=10)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)


class SimulatorProcess:
    """`python -m gcs.cli sim SCENARIO --mavlink udpin:127.0.0.1:0 ...` as a subprocess; `port` is the UDP port
    it printed."""

    def __init__(self, scenario: FilePath, log_path: FilePath, *arguments: str):
        command = [sys.executable, "-m", "gcs.cli", "sim", str(scenario), "--mavlink", "udpin:127.0.0.1:0", *arguments]
        self._log = log_path.open("w")
        self.process = subprocess.Popen(
            command, cwd=REPO, env=service_environment(), stdout=subprocess.PIPE, stderr=self._log, text=True
        )
        self.pid = self.process.pid
        line = self._first_line(timeout_s=60.0)
        self.port = json.loads(line)["port"]

    def _first_line(self, timeout_s: float) -> str:
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.append(self.process.stdout.readline()), daemon=True)
        reader.start()
        reader.join(timeout_s)
        assert lines and lines[0].strip(), "the simulator printed no address (see its log)"
        return lines[0]

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=5)
        self._log.close()
        if self.process.stdout is not None:
            self.process.stdout.close()
