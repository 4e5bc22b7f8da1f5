"""Bad cluster options of a sweep are one line before any work: worker counts, scheduler addresses.

``orchestrator.sweep`` checks them (``worker_count``, ``scheduler_address``: argparse types
of ``vbi study``, and checks of ``run_sweep``). "Nothing listening" is a port on this machine
that was just closed; "something else listening" is a plain TCP server that answers in another
protocol.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

import pytest

from orchestrator import sweep
from orchestrator.errors import VbiError
from orchestrator.paths import PACKAGE_ROOT as REPO_ROOT


@dataclass(frozen=True)
class Case:
    x: float

    @property
    def case_id(self) -> str:
        return f"x{self.x:g}"

    def to_dict(self) -> dict:
        return {"x": self.x}


def square(case: Case, workdir) -> dict:
    return {"y": case.x**2}


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def not_dask():
    """The address of a TCP server that answers every connection with an HTTP error."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    server.settimeout(0.2)
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
            conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    stop.set()
    thread.join()
    server.close()


def vbi_study(tmp_path, *options: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "orchestrator.cli", "study", "--quick", "--no-progress",
           "--out", str(tmp_path / "study"), *options]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO_ROOT, timeout=60)


def assert_one_line(done: subprocess.CompletedProcess, *fragments: str) -> None:
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith("vbi: error: ") and "Traceback" not in done.stderr
    for f in fragments:
        assert f in lines[0], lines[0]


@pytest.mark.parametrize("workers", ["-1", "0", "1.5", "two"])
def test_vbi_study_refuses_a_worker_count_at_once(tmp_path, workers):
    started = time.monotonic()
    assert_one_line(vbi_study(tmp_path, f"--workers={workers}"), "--workers", repr(workers))
    assert time.monotonic() - started < 30
    assert not (tmp_path / "study").exists()


def test_vbi_study_refuses_a_scheduler_where_nothing_listens(tmp_path):
    address = f"tcp://127.0.0.1:{closed_port()}"
    assert_one_line(vbi_study(tmp_path, "--scheduler", address), address, "no Dask scheduler")
    assert not (tmp_path / "study").exists()


@pytest.mark.parametrize("address", ["nonsense", "tcp://", "tcp://localhost:port",
                                     "http://localhost:8786", "localhost:99999"])  # fmt: skip
def test_vbi_study_refuses_a_malformed_scheduler_address(tmp_path, address):
    assert_one_line(vbi_study(tmp_path, "--scheduler", address), "--scheduler", repr(address))


def test_a_server_that_is_no_scheduler_is_refused(not_dask):
    with pytest.raises(Exception, match="not as a Dask scheduler"):
        sweep.scheduler_address(not_dask)


@pytest.mark.parametrize("n_workers", [0, -1])
def test_run_sweep_refuses_a_worker_count_before_writing(tmp_path, n_workers):
    with pytest.raises(VbiError, match="--workers"):
        sweep.run_sweep([Case(1.0)], square, tmp_path / "out", n_workers=n_workers,
                        progress=False)  # fmt: skip
    assert not (tmp_path / "out").exists()


def test_run_sweep_refuses_a_scheduler_where_nothing_listens(tmp_path):
    started = time.monotonic()
    with pytest.raises(VbiError, match="no Dask scheduler answers"):
        sweep.run_sweep([Case(1.0)], square, tmp_path / "out", progress=False,
                        scheduler=f"127.0.0.1:{closed_port()}")  # fmt: skip
    assert time.monotonic() - started < 5
    assert not (tmp_path / "out").exists()
