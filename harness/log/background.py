"""The log writer process: it turns the blocks of rows that the simulation hands over (see
harness.log.rows) into MCAP messages with a RunLog, on the other core.

The simulation and its writer share everything by file descriptor (``Fds``):
- the ring: a memfd that both map, holding the rows, then each slot's pickled events and mode
  flags (stuck, at_limit), then each slot's announcement;
- two counting eventfds: ``sent`` (one count per message) and ``free`` (one per slot handed back);
- a message pipe, written by the simulation, each message after its count (the writer reads the pipe only for a
  counted message, and a message beyond the pipe's buffer blocks the simulation until the writer reads it);
- a ready pipe, written by the writer: "ready" or its startup error, then "closed";
- an alive pipe, which nobody writes: its EOF tells the writer that the simulation is gone.

Writers are not forked from the simulation where it can be helped. Forking write-protects all of the
simulation's memory, and each page it writes while the writer lives is then copied first. That is
about 2,300 pages at 4.5 us each in a 10 s Panda run, 5 % of the run. Instead a small server
(``python -m harness.log.background FD``) forks them from its own memory. The server is started once per
simulation process with posix_spawn, which shares nothing, and it imports the writer's modules first.
It is started by the process's first background log, whose writer is forked from the simulation, as
are those of the runs before the server is up (its first fraction of a second).
"""

from __future__ import annotations

import contextlib
import mmap
import os
import pickle
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

BLOCK = 100  # communication points per block handed to the RunLog
SLOTS = 16  # blocks in the ring: the simulation waits only when the writer is this far behind
PAYLOAD = 32 * 1024  # bytes per slot for its block's events and mode flags, pickled (more: through the pipe)
WRITER_NAP = 2e-3  # s: the writer's sleep while no message is waiting (16 blocks are ~30 ms of simulation)
# Whether a process's writers come from a server (started by its first background log). `manip simulate`,
# one run per process, turns it off: the server would import its modules beside that run for nothing.
SERVER = True

ModeChanges = list[tuple[int, tuple[float, ...]]]  # (row in the block, the mode flags from that row on)


def row_width(n: int) -> int:
    """t, the FMU's output vector (4 n + 9), the torque (n), the mode flags: stuck (n) and at_limit (n), the
    stops' reactions tau_limit (n)."""
    return 1 + (4 * n + 9) + 4 * n


def ring_bytes(n: int) -> int:
    """The rows of the ring: SLOTS blocks of BLOCK rows of doubles."""
    return SLOTS * BLOCK * row_width(n) * 8


class Shared:
    """The ring's memory: rows (SLOTS x BLOCK x width doubles), payloads (SLOTS x PAYLOAD bytes) and
    announcements (SLOTS x (message number, rows, payload size: 0 none, -1 through the pipe))."""

    def __init__(self, fd: int, n: int, payload: int) -> None:
        rows = ring_bytes(n)
        self.mem = mmap.mmap(fd, Shared.nbytes(n, payload))
        self.rows = memoryview(self.mem)[:rows]
        self.ring = np.frombuffer(self.rows, dtype=np.float64).reshape(SLOTS, BLOCK, row_width(n))
        self.payload = np.frombuffer(self.mem, np.uint8, SLOTS * payload, rows).reshape(SLOTS, payload)
        self.announced = np.frombuffer(self.mem, np.int64, SLOTS * 3, rows + SLOTS * payload).reshape(SLOTS, 3)

    @staticmethod
    def nbytes(n: int, payload: int) -> int:
        return ring_bytes(n) + SLOTS * payload + SLOTS * 24


@dataclass(frozen=True)
class Fds:
    """The writer's ends (see the module's docstring)."""

    ring: int
    sent: int
    free: int
    messages: int
    ready: int
    alive: int

    def all(self) -> list[int]:
        return [self.ring, self.sent, self.free, self.messages, self.ready, self.alive]


@dataclass(frozen=True)
class Job:
    """What a writer needs besides its descriptors. ``make`` opens the RunLog; it must pickle (it goes
    to the server), so it is a module-level function or a partial of one."""

    n: int
    payload: int
    make: Callable[[], Any]
    sys_path: tuple[str, ...]


def fill_modes(block: np.ndarray, n: int, changes: ModeChanges, flags: np.ndarray) -> np.ndarray:
    """Write the mode columns (stuck, at_limit) of ``block`` from the flags in force at its start and their
    changes; returns the flags in force at its end."""
    lo, hi = block.shape[1] - 3 * n, block.shape[1] - n
    start = 0
    for row, new in changes:
        block[start:row, lo:hi] = flags
        start, flags = row, np.array(new, dtype=np.float64)
    block[start:, lo:hi] = flags
    return flags


def _take(fd: int) -> bool:
    """One count from a semaphore eventfd, without blocking."""
    try:
        os.eventfd_read(fd)
        return True
    except BlockingIOError:
        return False


def writer_main(job: Job, fds: Fds) -> None:
    """The writer: open the log, then turn the messages into log records until told to close, or until the
    simulation is gone (the file is then still finished with what came). Each processed slot is handed
    back through ``free``.

    Messages come in order, one ``sent`` count each: a block announced in the ring (its message number
    matches), or anything else through the pipe. The writer takes them and naps in between, and never
    sleeps on anything the simulation signals. A wake-up costs the waker: a pipe write to a blocked
    reader, or a semaphore release with a waiter, took the simulation 20-100 us each (Linux ran the
    woken writer on the simulating CPU, or paid the cross-CPU wake-up there), where a count nobody
    waits on takes 1-2 us. Only the close wakes the writer (SIGUSR1 ends its nap), when the simulation is
    done. Ctrl-C is for the simulation, which then closes the log: the writer ignores it."""
    from multiprocessing.connection import Connection

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGUSR1})  # pending until a nap takes it
    sys.path[:] = job.sys_path
    conn, ready = Connection(fds.messages, writable=False), Connection(fds.ready, readable=False)
    alive = Connection(fds.alive, writable=False)
    shared = Shared(fds.ring, job.n, job.payload)
    ring = shared.ring
    try:
        log = job.make()
    except Exception as e:
        ready.send((f"{type(e).__name__}: {e}", os.getpid()))
        return
    ready.send(("", os.getpid()))
    flags = np.zeros(2 * job.n)
    seq = blocks = 0
    try:
        while True:
            if not _take(fds.sent):
                if alive.poll():  # EOF: the simulation process is gone
                    break
                signal.sigtimedwait({signal.SIGUSR1}, WRITER_NAP)
                continue
            slot = blocks % SLOTS
            if shared.announced[slot, 0] != seq:
                msg = conn.recv()
            else:
                rows, size = int(shared.announced[slot, 1]), int(shared.announced[slot, 2])
                if size == 0:
                    events, modes = [], []
                else:
                    events, modes = pickle.loads(shared.payload[slot, :size] if size > 0 else conn.recv_bytes())
                msg = ("block", slot, rows, events, modes)
            seq += 1
            kind = msg[0]
            if kind == "block":
                _, slot, rows, events, modes = msg
                block = ring[slot, :rows]
                flags = fill_modes(block, job.n, modes, flags)
                log.log_block(block, events)
                blocks += 1
                os.eventfd_write(fds.free, 1)
            elif kind == "recorded":
                log.recorded(*msg[1:])
            elif kind == "metadata":
                log.metadata(msg[1], msg[2])
            elif kind == "close":
                break
    finally:
        log.close()
        # the file is complete: the simulation need not wait for the exit; with the writer's CPU time
        with contextlib.suppress(OSError):  # (nobody to tell if the simulation is gone)
            ready.send(("closed", os.getpid(), time.process_time()))


def _run_child(job: Job, fds: Fds, close: tuple[int, ...] = ()) -> None:
    """In a freshly forked writer: close the simulation's ends of the pipes (``close``: without that no
    EOF would come when the simulation dies), run it, then exit without unwinding the parent's state."""
    code = 0
    try:
        for f in close:
            os.close(f)
        writer_main(job, fds)
    except BaseException:  # the traceback goes to stderr; the simulation sees the EOF
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        os._exit(code)


# ---- the server ------------------------------------------------------------------


def serve(fd: int) -> None:
    """The server's loop: one request per message on the socket (a pickled Job, with the writer's
    descriptors), a writer forked for each; exits when the simulation process closes the socket."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # the writers are reaped by the kernel
    sock = socket.socket(fileno=fd)
    from . import load, writer  # noqa: F401
    from . import rows as log_rows  # noqa: F401 - what the writers need, imported once here

    sock.sendall(b"R")
    while True:
        try:
            msg, fdlist, _, _ = socket.recv_fds(sock, 1 << 20, 6)
        except OSError:
            return
        if not msg:
            return
        job = pickle.loads(msg)
        if os.fork() == 0:
            sock.close()
            _run_child(job, Fds(*fdlist))
        for f in fdlist:
            os.close(f)


class _Server:
    """The simulation process's handle on its server."""

    def __init__(self) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "harness.log.background", str(theirs.fileno())],
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL,
            env=env,
        )
        theirs.close()
        self.sock, self.up = ours, False

    def ready(self) -> bool:
        """Whether the server has imported its modules (never waits)."""
        if not self.up:
            self.sock.setblocking(False)
            with contextlib.suppress(BlockingIOError):
                self.up = self.sock.recv(1) == b"R"
            self.sock.setblocking(True)
        return self.up

    def start(self, job: Job, fds: Fds) -> bool:
        try:
            socket.send_fds(self.sock, [pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)], fds.all())
            return True
        except OSError:  # the server is gone
            return False


_server: _Server | None = None
_server_lock = threading.Lock()
_forked: list[int] = []  # writers forked from this process, reaped as they finish


def start_server() -> None:
    """Start this process's writer server, once: it lives until the process exits. One that died (it
    printed why) is not started again; the writers are then forked from here."""
    global _server
    with _server_lock:
        if _server is None:
            _server = _Server()


def server_ready(timeout: float = 0.0) -> bool:
    """Whether this process's server is up (waiting up to ``timeout`` s for it)."""
    start_server()
    assert _server is not None
    deadline = time.monotonic() + timeout
    while _server.proc.poll() is None:
        if _server.ready():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return False  # it died


def start_writer(job: Job, fds: Fds, ours: tuple[int, ...]) -> None:
    """Start a writer for a run: by the server once it is up, else forked from here, the server then
    started for the next run (unless SERVER is off). ``ours``: the simulation's ends of the pipes."""
    for pid in list(_forked):  # writers of earlier runs that have exited
        with contextlib.suppress(ChildProcessError):
            if os.waitpid(pid, os.WNOHANG)[0]:
                _forked.remove(pid)
    if SERVER and server_ready() and _server is not None and _server.start(job, fds):
        return
    pid = os.fork()
    if pid == 0:
        _run_child(job, fds, ours)
    _forked.append(pid)


if __name__ == "__main__":
    serve(int(sys.argv[1]))
