"""The bench's Dask cluster: a LocalCluster of P worker processes with one
thread each, or an existing cluster joined after a handshake bounded by
SCHEDULER_TIMEOUT_S, and the client that closes whole and quietly however the
bench ends.

A worker that dies loses no result: the scheduler runs its tasks again
elsewhere (up to TASK_RETRIES more times). Ctrl-C, SIGTERM or an error leave
nothing running and print nothing of Dask's: a signal to the process group
reaches none of the local workers (make_client), and the client and cluster
close whole and quietly (bench_client, close_quietly).
"""

from __future__ import annotations

import contextlib
import gc
import logging
import signal
import threading
import time

from swerve.diagrams import budget

TASK_RETRIES = 3
"""How many more times a task runs when its worker dies under it."""


SCHEDULER_TIMEOUT_S = 10.0
"""s: how long joining an existing cluster (``scheduler``) waits for its
scheduler to accept the connection and answer Dask's handshake before giving
up (an address where nothing listens, or something that never answers)."""


SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")
"""The address schemes of distributed's network transports that ``scheduler``
accepts (``tcp://`` when the address has none)."""


SCHEDULER_ADDRESSES = (
    "expected a scheduler's address, tcp://HOST:PORT (or tls://, ws://, wss://), "
    "as `dask scheduler` prints it"
)
"""What ``scheduler`` accepts, for the messages."""


class SchedulerError(Exception):
    """The ``scheduler`` address does not lead to a Dask scheduler: nothing
    answers there in time, or what answers is not one."""


def check_scheduler_address(address: str) -> str:
    """``address`` as distributed reads it (``tcp://`` when it names no scheme),
    or ValueError saying what is wrong with it; connects to nothing."""
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port, unparse_address

    scheme, loc = parse_address(address.strip(), strict=False)  # tcp:// when none
    if scheme not in SCHEDULER_SCHEMES:
        raise ValueError(f"{scheme}:// is not a Dask network transport; {SCHEDULER_ADDRESSES}")
    try:
        host, port = parse_host_port(loc)
    except ValueError:
        raise ValueError(f"no HOST:PORT; {SCHEDULER_ADDRESSES}") from None
    if not host:
        raise ValueError(f"no HOST; {SCHEDULER_ADDRESSES}")
    if not 1 <= int(port) <= 65535:
        raise ValueError(f"port {port} is not in 1-65535; {SCHEDULER_ADDRESSES}")
    args = _connection_args()
    if scheme == "tls" and args.get("ssl_context") is None:
        raise ValueError(
            "tls:// needs Dask's TLS configuration (distributed.comm.tls), and none is set"
        )
    if args.get("require_encryption") and scheme not in ("tls", "wss"):
        raise ValueError(
            f"{scheme}:// is not encrypted, and Dask's configuration requires encryption "
            "(distributed.comm.require-encryption): use tls://"
        )
    return unparse_address(scheme, loc)


def _connection_args() -> dict:
    """A client's connection arguments from Dask's configuration (TLS)."""
    from distributed.security import Security

    return Security().get_connection_args("client")


_HANDSHAKE_ERRORS = (OSError, TimeoutError, EOFError, ValueError, TypeError, KeyError, MemoryError)
"""What distributed's comm layer raises on a peer that is not Dask: a closed
stream (CommClosedError, an OSError), frames it cannot decode (ValueError,
msgpack's errors are ValueErrors), a frame length read from foreign bytes that
no memory holds (MemoryError), a reply that is not a handshake's dict
(TypeError, KeyError); TimeoutError when it never answers."""


def identify_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT_S) -> dict:
    """The identity of the Dask scheduler at ``address`` (checked by
    check_scheduler_address), or SchedulerError saying what answered there.
    One connection with distributed's handshake and the scheduler's
    ``identity`` call, within ``timeout`` s in all, then closed: distributed's
    own connection waits for the handshake's reply without end."""
    import asyncio

    from distributed.comm import parse_address, registry
    from distributed.core import send_recv

    scheme, loc = parse_address(address)
    connector = registry.get_backend(scheme).get_connector()
    deadline = time.monotonic() + timeout

    def left() -> float:
        return max(0.0, deadline - time.monotonic())

    async def identify() -> dict:
        args = _connection_args()
        try:
            comm = await asyncio.wait_for(connector.connect(loc, **args), left())
        except (OSError, TimeoutError, asyncio.TimeoutError) as err:
            why = _cause(err) or f"no connection within {timeout:g} s"
            raise SchedulerError(f"could not reach a Dask scheduler at {address}: {why}") from None
        try:
            local = comm.handshake_info()
            await asyncio.wait_for(comm.write(local), left())
            remote = await asyncio.wait_for(comm.read(), left())
            comm.remote_info = remote | {"address": comm.peer_address}
            comm.local_info = local | {"address": comm.local_address}
            comm.handshake_options = comm.handshake_configuration(comm.local_info, comm.remote_info)
            info = await asyncio.wait_for(send_recv(comm, op="identity", close=True), left())
        except (*_HANDSHAKE_ERRORS, asyncio.TimeoutError) as err:
            if isinstance(err, (TimeoutError, asyncio.TimeoutError)):
                why = f"no answer within {timeout:g} s"
            elif isinstance(err, OSError):
                why = "it closed the connection"
            else:
                why = f"its reply is not Dask's protocol: {type(err).__name__}"
            raise SchedulerError(
                f"reached {address} but it did not answer as a Dask scheduler ({why})"
            ) from None
        finally:
            comm.abort()
        kind = info.get("type") if isinstance(info, dict) else None
        if kind != "Scheduler":
            what = f"a Dask {kind}" if isinstance(kind, str) else "something else"
            raise SchedulerError(f"reached {address} but it is {what}, not a Dask scheduler")
        return info

    return asyncio.run(identify())


def _cause(err: BaseException) -> str:
    """The first error of ``err``'s chain, in words (an OSError's own)."""
    while err.__cause__ is not None:
        err = err.__cause__
    return getattr(err, "strerror", None) or str(err)


def make_client(
    workers: int | None = None, scheduler: str | None = None, local_directory: str | None = None
):
    """A Dask client: of an existing cluster at ``scheduler`` (its address
    checked, then its scheduler's handshake within SCHEDULER_TIMEOUT_S:
    ValueError or SchedulerError), or of a new LocalCluster of ``workers``
    processes (default: the cores), one thread each. Returns (client, cluster
    or None).

    A signal to the process group (a terminal's Ctrl-C, ``kill -TERM
    -PGID``) is for this process alone, which closes the cluster and so stops
    the workers: a worker that took a Ctrl-C would die printing its traceback,
    one killed by SIGTERM would be restarted by its nanny first. So the local
    cluster's threads, and the worker processes they start (restarted ones
    too), block SIGINT from birth, and each worker starts a session of its own
    (dask_setup) before it takes any task."""
    import os

    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        address = check_scheduler_address(scheduler)
        identify_scheduler(address)
        try:
            return Client(address, timeout=SCHEDULER_TIMEOUT_S), None
        except (OSError, TimeoutError) as err:  # it answered a moment ago
            why = _cause(err) or type(err).__name__
            raise SchedulerError(f"could not reach a Dask scheduler at {address}: {why}") from None
    from multiprocessing import resource_tracker

    # Started here, before SIGINT is blocked: multiprocessing starts it at the
    # first worker otherwise, and unblocks SIGINT in the thread that does.
    resource_tracker.ensure_running()
    cluster = None
    try:
        # Started whole: a signal that comes meanwhile is taken once it is up.
        with _deferred(*_STOPS), _blocked(signal.SIGINT):
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                # Its HTTP server (health, metrics) on a free port of this
                # host only: on 8787, taken by another cluster, it warns in 4 lines.
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                # Its own errors reach the user through the bench (a task's
                # failure, a lost worker retried); a worker's ERROR lines as a
                # signal ends it (a heartbeat's closed comm) would not be one line.
                silence_logs=logging.CRITICAL,
                preload=[__name__],  # dask_setup
                # The workers' scratch space (their worker-*.dirlock): a folder
                # of the bench's own, which bench_client removes however it ends.
                local_directory=local_directory,
            )
        return Client(cluster), cluster
    except BaseException:
        if cluster is not None:
            close_quietly(None, cluster)
        raise


def dask_setup(worker) -> None:
    """Run by each worker of make_client's local cluster as it starts (its
    preload): the worker leaves the bench's process group and terminal for a
    session of its own (make_client says why). It still ends with the bench:
    its nanny stops it, and it exits when the bench's process dies."""
    import os
    import warnings

    from swerve.diagrams.drake_messages import ModelWarning

    if hasattr(os, "setsid"):
        with contextlib.suppress(OSError):  # already a group's leader: left as it is
            os.setsid()
    # The bench said Drake's warnings about the arm once, before the workers
    # started; each worker loading the arm again would repeat them.
    warnings.simplefilter("ignore", ModelWarning)


_STOPS = (
    signal.SIGINT,
    *budget.TERMINATING,
    *((signal.SIGALRM,) if hasattr(signal, "SIGALRM") else ()),
)
"""The signals that stop a command: Ctrl-C, SIGTERM and SIGHUP, the wall-time
budget's timer (swerve.diagrams.budget)."""


@contextlib.contextmanager
def _blocked(*signums):
    """``signums`` blocked in this thread, and so in the threads it starts and
    the processes they start; one that arrives meanwhile is taken at the end."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signums)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextlib.contextmanager
def _deferred(*signums):
    """The Python handlers of ``signums`` (KeyboardInterrupt, budget's
    Terminated and WallTimeExceeded) run after the code inside, not in the
    middle of it: the first of them that comes meanwhile is handled at the
    end. Only in the main thread, where Python runs its handlers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handlers = {s: signal.getsignal(s) for s in signums}
    handlers = {s: h for s, h in handlers.items() if callable(h)}
    came = []
    for s in handlers:
        signal.signal(s, lambda signum, frame: came.append((signum, frame)))
    try:
        yield
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)
        for signum, frame in came[:1]:
            handlers[signum](signum, frame)


@contextlib.contextmanager
def bench_client(workers: int | None = None, scheduler: str | None = None):
    """make_client's client, closed with its cluster at the end by
    close_quietly, however the end comes (done, Ctrl-C, SIGTERM, the
    wall-time budget, an error): the outstanding tasks are dropped with the
    client and nothing of Dask's shutdown is printed."""
    import shutil
    import tempfile

    import dask

    scratch = tempfile.mkdtemp(prefix="swerve-dask-") if scheduler is None else None
    try:
        with dask.config.set({"temporary-directory": scratch} if scratch else {}):
            client, cluster = make_client(workers, scheduler, scratch)
            try:
                yield client
            finally:
                close_quietly(client, cluster)
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def close_quietly(client, cluster=None) -> None:
    """Closes ``cluster`` and ``client`` (either may be None) whole and
    silently: every logger silent meanwhile (asyncio's "Task exception was
    never retrieved" for the futures they drop included), their event loops'
    errors dropped, and a Ctrl-C, SIGTERM or the budget's end that comes
    meanwhile taken once they are closed (a cluster closed in half would leave
    its workers to log their lost scheduler). Bounded by distributed's own
    timeouts (a worker that does not stop within 4 s is killed)."""
    with _deferred(*_STOPS):
        previous = logging.root.manager.disable
        logging.disable(logging.CRITICAL)
        for loop in {getattr(client, "loop", None), getattr(cluster, "loop", None)} - {None}:
            asyncio_loop = getattr(loop, "asyncio_loop", None)
            if asyncio_loop is not None:
                asyncio_loop.set_exception_handler(lambda loop, context: None)
        # The local cluster first (its workers, then its scheduler): its
        # scheduler, in this process, would otherwise release the client's
        # outstanding tasks one by one (seconds for 10^4 of them).
        try:
            if cluster is not None:
                cluster.close()
        finally:
            if client is not None:
                client.close()
            gc.collect()  # the tasks the dropped futures left, while nothing logs
            logging.disable(previous)
