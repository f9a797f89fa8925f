"""`swerve bench` when things go wrong, through the command line: Ctrl-C and
SIGTERM to the process group (as a terminal and `kill -- -PGID` send them)
print one line and leave nothing, no output and no worker process, at any
moment; a bad --scheduler is refused before connecting (exit 2); one where
nothing listens, nothing answers or something other than Dask answers stops
after a bounded handshake with one line (exit 1); a method given twice is
refused (exit 2)."""

import contextlib
import os
import random
import signal
import socket
import subprocess
import threading
import time

import psutil
import pytest
from cli_runner import command, swerve

from swerve.analysis.bench_cluster import SCHEDULER_TIMEOUT_S


def _lines(text: str) -> list[str]:
    return text.strip("\n").split("\n") if text.strip() else []


class _Bench:
    """A `swerve bench` in a session of its own (so that a signal to its
    process group is a terminal's), its stderr read as it comes (bytes: the
    progress line is redrawn with \\r), its descendants recorded as they start."""

    def __init__(self, cwd, *args):
        self.proc = subprocess.Popen(
            command() + ["bench", *args],
            cwd=cwd,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        self.err = b""
        self.descendants: set[psutil.Process] = set()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        while chunk := os.read(self.proc.stderr.fileno(), 65536):
            self.err += chunk

    def _record(self):
        with contextlib.suppress(psutil.Error):
            self.descendants |= set(psutil.Process(self.proc.pid).children(recursive=True))

    def wait_for(self, condition, timeout=60.0):
        """Waits until ``condition(self)`` holds, recording descendants."""
        deadline = time.monotonic() + timeout
        while not condition(self):
            assert self.proc.poll() is None, self.err.decode()
            assert time.monotonic() < deadline, f"timed out; stderr: {self.err.decode()}"
            self._record()
            time.sleep(0.05)
        self._record()

    def signal_group(self, signum, timeout=60.0):
        """Sends ``signum`` to the process group; the exit code, stderr (text)
        and the seconds to exit."""
        os.killpg(self.proc.pid, signum)
        sent = time.monotonic()
        code = self.proc.wait(timeout)
        took = time.monotonic() - sent
        self._reader.join(5)
        return code, self.err.decode(), took

    def leftovers(self, grace=10.0) -> list:
        """The descendants still running ``grace`` s after the exit at most."""
        _, alive = psutil.wait_procs(list(self.descendants), timeout=grace)
        return [p for p in alive if _running(p)]


def _running(p: psutil.Process) -> bool:
    try:
        return p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _workers_started(bench: _Bench) -> bool:
    return any("spawn_main" in " ".join(p.cmdline()) for p in bench.descendants if _running(p))


def _assert_interrupted(bench, signum, tmp_path, *, lines_before: int):
    code, err, took = bench.signal_group(signum)
    word = "interrupted" if signum == signal.SIGINT else "terminated"
    assert code == (130 if signum == signal.SIGINT else 143), err
    lines = _lines(err)
    # The one line, after what was on the terminal already (the "drawing" line
    # and the progress line, ended with a newline).
    assert lines[-1] == f"swerve bench: {word}, nothing written", err
    assert len(lines) <= lines_before + 1, err
    assert "Traceback" not in err and "Task exception" not in err, err
    assert took < 30, took
    assert list(tmp_path.iterdir()) == []  # no folder, temporary or lock
    assert bench.leftovers() == []


def test_ctrl_c_while_drawing_the_problems_prints_one_line_and_leaves_nothing(tmp_path):
    # 500 problems: submitted at once, then drawn for minutes.
    bench = _Bench(tmp_path, "--problems", "500", "--workers", "2", "--out", "b")
    bench.wait_for(lambda b: b"drawing" in b.err)
    time.sleep(3)  # the workers busy drawing, the bench waiting for their problems
    assert _workers_started(bench)
    _assert_interrupted(bench, signal.SIGINT, tmp_path, lines_before=1)


def test_ctrl_c_while_the_workers_start_prints_one_line_and_leaves_nothing(tmp_path):
    bench = _Bench(tmp_path, "--problems", "10000", "--workers", "2", "--out", "b")
    bench.wait_for(_workers_started)
    _assert_interrupted(bench, signal.SIGINT, tmp_path, lines_before=1)


def test_sigterm_during_the_runs_prints_one_line_and_leaves_nothing(tmp_path):
    bench = _Bench(tmp_path, "--problems", "2", "--workers", "2", "--out", "b")
    bench.wait_for(lambda b: b" runs, " in b.err, timeout=120)
    _assert_interrupted(bench, signal.SIGTERM, tmp_path, lines_before=2)


@pytest.mark.parametrize("address", ["garbage", "", "udp://1.2.3.4:5", "tcp://h:99999"])
def test_a_bad_scheduler_address_is_refused_before_connecting(tmp_path, address):
    done = swerve("bench", "--problems", "1", "--scheduler", address, "--out", "b", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert len(_lines(done.stderr)) == 1, done.stderr
    assert "--scheduler" in done.stderr and "tcp://HOST:PORT" in done.stderr
    assert list(tmp_path.iterdir()) == []


@contextlib.contextmanager
def _server(answer):
    """A TCP server on 127.0.0.1 in a thread, calling ``answer(conn)`` on each
    connection; yields its address; closed at the end."""
    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(0.1)
    stop, conns = threading.Event(), []

    def serve():
        while not stop.is_set():
            try:
                conn, _ = listener.accept()
            except TimeoutError:
                continue
            conns.append(conn)
            with contextlib.suppress(OSError):
                answer(conn)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        for conn in conns:
            conn.close()
        listener.close()


def _silent(conn):
    pass  # accepts, keeps the connection open, never answers


def _noise(conn):
    conn.sendall(random.Random(0).randbytes(4096))


def _http(conn):
    conn.settimeout(2)
    conn.recv(65536)
    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
    conn.close()


def _bench_at(tmp_path, address):
    start = time.monotonic()
    done = swerve("bench", "--problems", "1", "--scheduler", address, "--out", "b", cwd=tmp_path)
    return done, time.monotonic() - start


def test_a_scheduler_where_nothing_listens_is_one_line(tmp_path):
    with socket.create_server(("127.0.0.1", 0)) as s:
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"  # closed: nothing listens there
    done, took = _bench_at(tmp_path, address)
    assert done.returncode == 1, done.stderr
    assert _lines(done.stderr) == [
        f"swerve bench: error: could not reach a Dask scheduler at {address}: Connection "
        "refused; nothing run or written"
    ]
    assert took < SCHEDULER_TIMEOUT_S
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("answer", [_silent, _noise, _http])
def test_a_scheduler_that_is_not_dask_is_one_line_after_a_bounded_handshake(tmp_path, answer):
    with _server(answer) as address:
        done, took = _bench_at(tmp_path, address)
    assert done.returncode == 1, done.stderr
    lines = _lines(done.stderr)
    assert len(lines) == 1, done.stderr
    assert f"reached {address} but it did not answer as a Dask scheduler" in lines[0]
    assert "internal error" not in lines[0]
    assert took < SCHEDULER_TIMEOUT_S + 15  # the handshake's bound, and the command's start
    if answer is _silent:
        assert f"no answer within {SCHEDULER_TIMEOUT_S:g} s" in lines[0]
        assert took >= SCHEDULER_TIMEOUT_S
    assert list(tmp_path.iterdir()) == []


def test_a_method_given_twice_is_refused(tmp_path):
    done = swerve(
        "bench", "--problems", "1", "--methods", "governed", "governed", "--out", "b", cwd=tmp_path
    )
    assert done.returncode == 2, done.stderr
    assert "--methods" in done.stderr and "governed" in done.stderr
    assert "Traceback" not in done.stderr
    assert list(tmp_path.iterdir()) == []
    help_text = " ".join(swerve("bench", "--help").stdout.split())
    assert "each at most once" in help_text
    assert f"within {SCHEDULER_TIMEOUT_S:g} s" in help_text  # --scheduler's, the constant's
