"""The simulation loop's side of a run log: communication points as rows of a ring of blocks.

A row is [t_ns, the FMU's output vector (q, qd, qdd, tau_f, p_tool, quat_tool, kinetic,
potential: 4 n + 9), the torque applied from t on (n), the mode flags (stuck n, at_limit n), the stops'
reactions tau_limit (n)]. The loop costs no copy per step beyond the torque's own: the FMU writes its
outputs straight into the current row (``read_outputs``, and tau_limit beside them), the torque is written
into the row and set on the FMU from there (``commit``), and the mode flags, which change only at friction
and stop events, are recorded when they change (``modes``) and filled into the rows when their block is
handed over. A full block goes
to a RunLog, in this process (``ForegroundLog``) or in a writer process through shared memory
(``BackgroundLog``, harness.log.background). Friction events travel with their block and keep their
place among the states.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import select
import signal
import sys
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from . import background as log_writer
from .background import BLOCK, SLOTS, ModeChanges, fill_modes, row_width
from .read import LogError
from .writer import RunLog

CLOSE_TIMEOUT = 60.0  # s: for the writer to finish the file once the simulation is done (it takes ms)
WRITER_POLL = 0.5  # s: while waiting for a free slot, how often to check that the writer is alive

Events = list[tuple[int, int, Any]]  # (row in the block, t_ns, message); row -1: before the block's first


class Rows:
    """The ring of rows and the cursor: the current row of the current block (slot). Subclasses say
    where a full block goes (``_hand_over``) and when a slot may be filled again (``_next_slot``)."""

    def __init__(self, n: int, buffer: Any, limits: bool = False) -> None:
        self.n, self.w = n, 4 * n + 9
        self.limits = limits  # the run's arm has stops: their reactions are read into the rows
        self.width = row_width(n)
        self._ring = np.frombuffer(buffer, dtype=np.float64).reshape(SLOTS, BLOCK, self.width)
        self._flat = self._ring.reshape(-1)
        self._outputs = [self._ring[s, :, 1 : 1 + self.w] for s in range(SLOTS)]
        self._address = self._ring.ctypes.data
        self._slot, self._k = 0, 0
        self._events: Events = []
        self._modes: ModeChanges = []

    @staticmethod
    def buffer_size(n: int) -> int:
        return log_writer.ring_bytes(n)

    def read_outputs(
        self, read_into: Callable[[int], None], read_limits_into: Callable[[int], None] | None = None
    ) -> np.ndarray:
        """The FMU's output vector read into the current row (``read_into(address)``), and the stops'
        reactions into their columns (``read_limits_into``, where the run has stops); a view of the outputs,
        valid until the row's block comes round again (SLOTS blocks later)."""
        slot, k = self._slot, self._k
        row = self._address + 8 * (slot * BLOCK + k) * self.width
        read_into(row + 8)
        if read_limits_into is not None:
            read_limits_into(row + 8 * (self.width - self.n))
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

    def modes(self, flags: Sequence[float]) -> None:
        """The mode flags (stuck n, then at_limit n) from the current row on (at the start, and after each
        step with events)."""
        self._modes.append((self._k, tuple(float(x) for x in flags)))

    def event(self, t_ns: int, message: str) -> None:
        """A friction event after the last committed row."""
        self._events.append((self._k - 1, t_ns, message))

    def controller(self, t_ns: int, signals: dict[str, Sequence[float]]) -> None:
        """A controller's signals at t_ns (harness.ssp_simulate), handed over with the block after the last
        committed row, as the events are."""
        self._events.append((self._k - 1, t_ns, ("controller", {k: list(map(float, v)) for k, v in signals.items()})))

    def flush(self) -> None:
        """Hand over the committed rows of the current block (and its events) now. The current row, whose
        outputs may have been read already (a message logged between read_outputs and commit), moves to the
        first row of the next block."""
        if self._k or self._events:
            current = self._ring[self._slot, self._k].copy()
            self._next_block()
            self._ring[self._slot, 0] = current

    def _next_block(self) -> None:
        # a flag change at the uncommitted row belongs to the next block, at its row 0
        carry = [(0, f) for row, f in self._modes if row >= self._k]
        self._hand_over(self._slot, self._k, self._events, [c for c in self._modes if c[0] < self._k])
        self._k, self._events, self._modes = 0, [], carry
        self._slot = (self._slot + 1) % SLOTS
        self._next_slot()

    def _hand_over(self, slot: int, rows: int, events: Events, modes: ModeChanges) -> None:
        raise NotImplementedError

    def _next_slot(self) -> None:
        raise NotImplementedError


class ForegroundLog(Rows):
    """Rows written by a RunLog in this process, a block at a time (short runs, replay, batch runs)."""

    def __init__(self, log: RunLog, n: int) -> None:
        super().__init__(n, bytearray(Rows.buffer_size(n)), log.limits)
        self.log, self.path = log, log.path
        self._flags = np.zeros(2 * n)

    def _hand_over(self, slot: int, rows: int, events: Events, modes: ModeChanges) -> None:
        block = self._ring[slot, :rows]
        self._flags = fill_modes(block, self.n, modes, self._flags)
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


class BackgroundLog(Rows):
    """Rows written by a RunLog in a writer process, on the other core (see harness.log.background: the
    ring is shared memory, and the writer is forked by a server, not by this process). Per full block
    the writer gets an announcement in the ring and one ``sent`` count, and hands the slot back once
    written. ``make`` opens the RunLog in the writer; it must pickle."""

    def __init__(self, path: str | Path, n: int, make: Callable[[], RunLog], limits: bool = False) -> None:
        self.path = Path(path)
        try:  # a path that cannot be written fails here, before the simulation starts
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.open("wb").close()
        except OSError as e:
            raise LogError(f"{self.path}: cannot open the log: {e.strerror or e}") from None
        payload = log_writer.PAYLOAD
        ring = os.memfd_create("manip-log", os.MFD_CLOEXEC)
        os.ftruncate(ring, log_writer.Shared.nbytes(n, payload))
        self._shared = log_writer.Shared(ring, n, payload)
        super().__init__(n, self._shared.rows, limits)
        self._payload, self._announced = self._shared.payload, self._shared.announced
        self._announced[:, 0] = -1
        flags = os.EFD_SEMAPHORE | os.EFD_NONBLOCK | os.EFD_CLOEXEC
        self._sent, self._free = os.eventfd(0, flags), os.eventfd(SLOTS - 1, flags)  # the slot being filled is taken
        (msg_r, msg_w), (ready_r, ready_w), (alive_r, alive_w) = os.pipe(), os.pipe(), os.pipe()
        fds = log_writer.Fds(ring, self._sent, self._free, msg_r, ready_w, alive_r)
        job = log_writer.Job(n, payload, make, tuple(sys.path))
        try:
            log_writer.start_writer(job, fds, (msg_w, ready_r, alive_w))
        finally:
            for fd in (ring, msg_r, ready_w, alive_r):  # the writer's ends: it has its own now
                os.close(fd)
        self._conn, self._ready = Connection(msg_w, readable=False), Connection(ready_r, writable=False)
        self._alive = alive_w  # held open, never written: its EOF tells the writer that we are gone
        self._pid: int | None = None
        self.writer_cpu: float | None = None  # s, the writer's CPU time (once closed)
        self._started, self._open = False, True
        self._seq = 0  # messages sent so far

    def _check_ready(self, wait: bool = False) -> None:
        """Raise the writer's startup error, if any. Its "ready" is read once it has come (``wait``: wait
        for it); the simulation does not wait for the writer to open the file."""
        if self._started or not (wait or self._ready.poll()):
            return
        try:
            err, self._pid = self._ready.recv()
        except EOFError:
            err = "the writer process exited"
        self._started = True
        if err:
            self._shut()
            raise LogError(f"{self.path}: cannot open the log: {err}")

    def _died(self) -> LogError:
        self._check_ready(wait=True)  # a startup error explains it best
        self._shut()
        return LogError(f"{self.path}: the log writer process died")

    def _pipe(self, data: bytes) -> None:
        try:
            self._conn.send_bytes(data)
        except OSError:  # the writer's end is closed: it died
            raise self._died() from None

    def _send(self, msg: tuple[Any, ...]) -> None:
        # The count goes first: the writer reads the pipe only for a counted message, and a message beyond the
        # pipe's buffer (64 KiB) blocks this write until the writer reads it.
        self._check_ready()
        self._seq += 1
        os.eventfd_write(self._sent, 1)
        self._pipe(pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL))

    def _hand_over(self, slot: int, rows: int, events: Events, modes: ModeChanges) -> None:
        size, piped = 0, b""
        if events or modes:
            data = pickle.dumps((events, modes), protocol=pickle.HIGHEST_PROTOCOL)
            size = len(data)
            if size <= self._payload.shape[1]:
                self._payload[slot, :size] = np.frombuffer(data, np.uint8)
            else:  # very many events in one block: the writer reads them from the pipe, once counted (_send)
                piped, size = data, -1
        self._check_ready()
        self._announced[slot] = self._seq, rows, size  # the count below orders these stores before the writer's read
        self._seq += 1
        os.eventfd_write(self._sent, 1)
        if piped:
            self._pipe(piped)

    def _next_slot(self) -> None:
        while True:  # the next slot, once the writer has handed it back
            try:
                os.eventfd_read(self._free)
                return
            except BlockingIOError:
                pass
            readable, _, _ = select.select([self._free, self._ready], [], [], WRITER_POLL)
            if self._ready in readable:
                self._check_ready()
                if self._ready.poll():  # after "ready", only EOF (or an early "closed") comes before the close
                    raise self._died()

    def recorded(self, t_ns: int, q: Sequence[float], qd: Sequence[float], effort: Sequence[float]) -> None:
        self.flush()
        self._send(("recorded", t_ns, list(q), list(qd), list(effort)))


    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.flush()
        self._send(("metadata", name, data))

    def _shut(self) -> None:
        """Close our descriptors (the writer finishes on its own, or has)."""
        if not self._open:
            return
        self._open = False
        self._conn.close()
        self._ready.close()
        for fd in (self._alive, self._sent, self._free):
            os.close(fd)

    def close(self) -> None:
        if not self._open:
            return
        closed = ""
        try:
            self.flush()
            self._send(("close",))
            self._check_ready(wait=True)
            if self._pid is not None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(self._pid, signal.SIGUSR1)  # end its nap: the simulation waits now
            try:  # "closed" once the file is complete; the exiting process is reaped later
                if self._ready.poll(CLOSE_TIMEOUT):
                    closed, _, self.writer_cpu = self._ready.recv()
                else:  # a writer that never finishes (a bug) must not hang the simulation
                    if self._pid is not None:
                        with contextlib.suppress(ProcessLookupError):
                            os.kill(self._pid, signal.SIGKILL)
                    closed = f"no answer within {CLOSE_TIMEOUT:g} s"
            except (EOFError, OSError):
                closed = "it exited"
        finally:
            self._shut()
        if closed != "closed":
            raise LogError(f"{self.path}: the log writer process failed ({closed})")
