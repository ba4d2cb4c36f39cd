"""The simulation loop's side of a run log: communication points as rows of a ring of blocks.

A row is [t_ns, the FMU's output vector (q, qd, qdd, tau_f, p_tool, quat_tool, kinetic,
potential: 4 n + 9), the torque applied from t on (n), the stuck flags (n)]. The loop costs
no copy per step beyond the torque's own: the FMU writes its outputs straight into the current
row (``read_outputs``), the torque is written into the row and set on the FMU from there
(``commit``), and the stuck flags, which change only at friction events, are recorded when they
change (``stuck``) and filled into the rows when their block is handed over. A full block goes
to a RunLog, in this process (``ForegroundLog``) or in a forked writer process through shared
memory (``BackgroundLog``). Friction events travel with their block and keep their place among
the states.
"""

from __future__ import annotations

import contextlib
import mmap
import os
import pickle
import signal
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .mcap_log import LogError, RunLog

BLOCK = 100  # communication points per block handed to the RunLog
SLOTS = 16  # blocks in the ring: the simulation waits only when the writer process is this far behind
WRITER_POLL = 0.5  # s: while waiting for a free slot, how often to check that the writer is alive
WRITER_NAP = 2e-3  # s: the writer's sleep while no message is waiting (16 blocks are ~30 ms of simulation)
CLOSE_TIMEOUT = 60.0  # s: for the writer to finish the file once the simulation is done (it takes ms)
PAYLOAD = 32 * 1024  # bytes per slot for its block's events and stuck flags, pickled (more: through the pipe)

Events = list[tuple[int, int, str]]  # (row in the block, t_ns, message); row -1: before the block's first
StuckChanges = list[tuple[int, tuple[bool, ...]]]  # (row in the block, the flags from that row on)


def fill_stuck(block: np.ndarray, n: int, changes: StuckChanges, flags: np.ndarray) -> np.ndarray:
    """Write the stuck columns of ``block`` from the flags in force at its start and their changes;
    returns the flags in force at its end."""
    start = 0
    for row, new in changes:
        block[start:row, -n:] = flags
        start, flags = row, np.array(new, dtype=np.float64)
    block[start:, -n:] = flags
    return flags


class Rows:
    """The ring of rows and the cursor: the current row of the current block (slot). Subclasses say
    where a full block goes (``_hand_over``) and when a slot may be filled again (``_next_slot``)."""

    def __init__(self, n: int, buffer: Any) -> None:
        self.n, self.w = n, 4 * n + 9
        self.width = 1 + self.w + 2 * n
        self._ring = np.frombuffer(buffer, dtype=np.float64).reshape(SLOTS, BLOCK, self.width)
        self._flat = self._ring.reshape(-1)
        self._outputs = [self._ring[s, :, 1 : 1 + self.w] for s in range(SLOTS)]
        self._address = self._ring.ctypes.data
        self._slot, self._k = 0, 0
        self._events: Events = []
        self._stuck: StuckChanges = []

    @staticmethod
    def buffer_size(n: int) -> int:
        return SLOTS * BLOCK * (1 + (4 * n + 9) + 2 * n) * 8

    def read_outputs(self, read_into: Callable[[int], None]) -> np.ndarray:
        """The FMU's output vector read into the current row (``read_into(address)``); a view of it, valid
        until the row's block comes round again (SLOTS blocks later)."""
        slot, k = self._slot, self._k
        read_into(self._address + 8 * ((slot * BLOCK + k) * self.width + 1))
        return self._outputs[slot][k]

    def commit(self, t_ns: int, tau: Sequence[float] | np.ndarray) -> int:
        """Complete the current row with t and the torque applied from t on, and move to the next row.
        Returns the torque's address in the row (for the FMU's setter: the torque is copied once)."""
        i = (self._slot * BLOCK + self._k) * self.width
        j = i + 1 + self.w
        self._flat[i] = t_ns
        self._flat[j : j + self.n] = tau
        self._k += 1
        if self._k == BLOCK:
            self._next_block()
        return self._address + 8 * j

    def stuck(self, flags: Sequence[bool] | Sequence[int]) -> None:
        """The stuck flags from the current row on (at the start, and after each step with events)."""
        self._stuck.append((self._k, tuple(bool(x) for x in flags)))

    def event(self, t_ns: int, message: str) -> None:
        """A friction event after the last committed row."""
        self._events.append((self._k - 1, t_ns, message))

    def flush(self) -> None:
        """Hand over the committed rows of the current block (and its events) now."""
        if self._k or self._events:
            self._next_block()

    def _next_block(self) -> None:
        # a flag change at the uncommitted row belongs to the next block, at its row 0
        carry = [(0, f) for row, f in self._stuck if row >= self._k]
        self._hand_over(self._slot, self._k, self._events, [c for c in self._stuck if c[0] < self._k])
        self._k, self._events, self._stuck = 0, [], carry
        self._slot = (self._slot + 1) % SLOTS
        self._next_slot()

    def _hand_over(self, slot: int, rows: int, events: Events, stuck: StuckChanges) -> None:
        raise NotImplementedError

    def _next_slot(self) -> None:
        raise NotImplementedError


class ForegroundLog(Rows):
    """Rows written by a RunLog in this process, a block at a time (short runs, replay, batch runs)."""

    def __init__(self, log: RunLog, n: int) -> None:
        super().__init__(n, bytearray(Rows.buffer_size(n)))
        self.log, self.path = log, log.path
        self._flags = np.zeros(n)

    def _hand_over(self, slot: int, rows: int, events: Events, stuck: StuckChanges) -> None:
        block = self._ring[slot, :rows]
        self._flags = fill_stuck(block, self.n, stuck, self._flags)
        self.log.log_block(block, events)

    def _next_slot(self) -> None:
        pass

    def recorded(self, t_ns: int, q: Sequence[float], qd: Sequence[float], effort: Sequence[float]) -> None:
        self.flush()
        self.log.recorded(t_ns, q, qd, effort)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.flush()
        self.log.metadata(name, data)

    def close(self) -> None:
        try:
            self.flush()
        finally:
            self.log.close()


def _writer_main(
    conn: Any,
    ready: Any,
    sent: Any,
    free: Any,
    ring: np.ndarray,
    announced: np.ndarray,
    payload: np.ndarray,
    make: Callable[[], RunLog],
    parent_ends: tuple[Any, ...],
) -> None:
    """The writer process: open the log, then turn blocks of raw numbers (rows of the shared ring) into
    messages until told to close, or until the simulation process disappears (the log is then still
    finished). Each processed slot is handed back through ``free``.

    Messages come in order, one ``sent`` count each: a block announced in shared memory (``announced``
    [slot] = (its number in the message sequence, rows, the size of its events and stuck flags pickled
    into ``payload[slot]``: 0 none, -1 too many, sent through the pipe)), or anything else through the
    pipe. The writer
    takes them and naps in between; it never sleeps on anything the simulation signals. A wake-up costs
    the waker: a pipe write to a blocked reader, or a semaphore release with a waiter, took the
    simulation 20-100 us each (Linux ran the woken writer on the simulating CPU, or paid the
    cross-CPU wake-up there), where a release nobody waits on takes 1 us. Only the close wakes the
    writer (SIGUSR1 ends its nap), when the simulation is done."""
    for end in parent_ends:  # the parent's pipe ends, inherited by fork
        end.close()
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGUSR1})  # pending until a nap takes it
    parent = os.getppid()
    try:
        log = make()
    except Exception as e:
        ready.send(f"{type(e).__name__}: {e}")
        return
    ready.send("")
    n = (ring.shape[2] - 10) // 6
    flags = np.zeros(n)
    seq = blocks = 0
    try:
        while True:
            if not sent.acquire(False):
                if os.getppid() != parent:  # the simulation died: finish the file with what came
                    break
                signal.sigtimedwait({signal.SIGUSR1}, WRITER_NAP)
                continue
            slot = blocks % SLOTS
            if announced[slot, 0] != seq:
                msg = conn.recv()
            else:
                rows, size = int(announced[slot, 1]), int(announced[slot, 2])
                if size == 0:
                    events, stuck = [], []
                else:
                    events, stuck = pickle.loads(payload[slot, :size] if size > 0 else conn.recv_bytes())
                msg = ("block", slot, rows, events, stuck)
            seq += 1
            kind = msg[0]
            if kind == "block":
                _, slot, rows, events, stuck = msg
                block = ring[slot, :rows]
                flags = fill_stuck(block, n, stuck, flags)
                log.log_block(block, events)
                blocks += 1
                free.release()
            elif kind == "recorded":
                log.recorded(*msg[1:])
            elif kind == "metadata":
                log.metadata(msg[1], msg[2])
            elif kind == "close":
                break
    finally:
        log.close()
        ready.send("closed")  # the file is complete: the parent need not wait for this process to exit


class BackgroundLog(Rows):
    """Rows written by a RunLog in a forked process, on the other core. The ring is shared memory;
    per full block the writer gets a few bytes naming it, and hands the slot back once written."""

    def __init__(self, path: str | Path, n: int, make: Callable[[], RunLog]) -> None:
        import multiprocessing as mp

        self.path = Path(path)
        try:  # a path that cannot be written fails here, before the simulation starts
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.open("wb").close()
        except OSError as e:
            raise LogError(f"{self.path}: cannot open the log: {e.strerror or e}") from None
        size = Rows.buffer_size(n)  # then the payloads, then the announcements
        self._mem = mmap.mmap(-1, size + SLOTS * PAYLOAD + SLOTS * 24)  # anonymous, MAP_SHARED: shared after fork
        super().__init__(n, memoryview(self._mem)[:size])
        self._payload = np.frombuffer(self._mem, np.uint8, SLOTS * PAYLOAD, size).reshape(SLOTS, PAYLOAD)
        self._announced = np.frombuffer(self._mem, np.int64, SLOTS * 3, size + SLOTS * PAYLOAD).reshape(SLOTS, 3)
        self._announced[:, 0] = -1
        self._seq = 0  # messages sent so far
        # fork before anything opens the writer: the child builds the RunLog (and its Rust writer) itself,
        # while the simulation starts; its "ready" (or its error) is read once it has come
        ctx = mp.get_context("fork")
        recv, self._conn = ctx.Pipe(duplex=False)
        self._ready, ready_send = ctx.Pipe(duplex=False)
        self._free = ctx.Semaphore(SLOTS - 1)  # the slot being filled is taken
        self._sent = ctx.Semaphore(0)  # one per message (see _writer_main)
        shared = (self._sent, self._free, self._ring, self._announced, self._payload)
        self._proc: Any = ctx.Process(
            target=_writer_main,
            args=(recv, ready_send, *shared, make, (self._conn, self._ready)),
            daemon=True,
        )
        self._proc.start()
        recv.close()
        ready_send.close()
        self._started = False

    def _check_ready(self, wait: bool = False) -> None:
        """Raise the writer's startup error, if any. Its "ready" is read once it has come (``wait``: wait
        for it); the simulation does not wait for the writer to open the file."""
        if self._started or not (wait or self._ready.poll()):
            return
        try:
            err = self._ready.recv()
        except EOFError:
            err = "the writer process exited"
        self._started = True
        if err:
            self._ready.close()
            self._proc.join()
            self._proc = None
            raise LogError(f"{self.path}: cannot open the log: {err}")

    def _died(self) -> LogError:
        self._check_ready(wait=True)  # a startup error explains it best
        self._proc.join(1.0)
        return LogError(f"{self.path}: the log writer process died (exit code {self._proc.exitcode})")

    def _send(self, msg: tuple[Any, ...]) -> None:
        self._check_ready()
        self._pipe(pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL))
        self._seq += 1
        self._sent.release()

    def _hand_over(self, slot: int, rows: int, events: Events, stuck: StuckChanges) -> None:
        size = 0
        if events or stuck:
            data = pickle.dumps((events, stuck), protocol=pickle.HIGHEST_PROTOCOL)
            size = len(data)
            if size <= PAYLOAD:
                self._payload[slot, :size] = np.frombuffer(data, np.uint8)
            else:  # very many events in one block: the writer reads them from the pipe
                self._pipe(data)
                size = -1
        self._check_ready()
        self._announced[slot] = self._seq, rows, size  # the release orders these stores before the writer's read
        self._seq += 1
        self._sent.release()

    def _pipe(self, data: bytes) -> None:
        try:
            self._conn.send_bytes(data)
        except OSError:  # the writer's end is closed: it died
            raise self._died() from None

    def _next_slot(self) -> None:
        while not self._free.acquire(timeout=WRITER_POLL):  # the next slot, once the writer has handed it back
            if not self._proc.is_alive():
                raise self._died()

    def recorded(self, t_ns: int, q: Sequence[float], qd: Sequence[float], effort: Sequence[float]) -> None:
        self.flush()
        self._send(("recorded", t_ns, list(q), list(qd), list(effort)))

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.flush()
        self._send(("metadata", name, data))

    def close(self) -> None:
        if self._proc is None:
            return
        closed = ""
        try:
            self.flush()
            self._send(("close",))
            with contextlib.suppress(ProcessLookupError):
                os.kill(self._proc.pid, signal.SIGUSR1)  # end its nap: the simulation waits now
            self._check_ready(wait=True)
        finally:
            self._conn.close()
            proc, self._proc = self._proc, None
            if proc is not None:  # None: the startup error was raised, the process is gone
                try:  # "closed" once the file is complete; the exiting process is reaped later
                    if self._ready.poll(CLOSE_TIMEOUT):
                        closed = self._ready.recv()
                    else:  # a writer that never finishes (a bug) must not hang the simulation
                        proc.kill()
                        closed = f"no answer within {CLOSE_TIMEOUT:g} s"
                except (EOFError, OSError):
                    proc.join()
                self._ready.close()
        if proc is not None and closed != "closed":
            raise LogError(f"{self.path}: the log writer process failed ({closed or f'exit code {proc.exitcode}'})")
