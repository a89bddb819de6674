"""Worker transport: forked processes that each step one :class:`~quadinspect.sim.envgroup.EnvGroup`.

Commands travel through shared memory (``sync[w, 0]`` is bumped, ``cmd`` holds op and flags) with one
byte on a pipe to wake the worker; completion is ``sync[w, 1]`` catching up, which the parent polls:
waking a blocked process cost ~0.9 ms per step on this kind of VM, polling costs nothing, and the
worker's own wake-up hides behind the parent's share of the envs. Payloads (new worlds) and errors
go over a multiprocessing pipe.

A worker never outlives its parent. Only the parent holds the write end of a worker's command pipe:
the child closes every pipe end it inherited (its own write end, its siblings' and those of other
pools), so the parent's death is an end-of-file on the pipe. A worker also polls ``os.getppid()``
while idle, for a parent whose pipe ends some other forked process inherited. A pool the parent never
closed (an exception before ``close()``) is closed at interpreter exit by a multiprocessing finalizer
that runs before multiprocessing joins its children (the workers ignore SIGTERM, so without it the
exit would wait for them forever).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import select
import signal
from collections.abc import Callable
from multiprocessing import util as mp_util

import numpy as np

from quadinspect.sim.envgroup import OP_CLOSE, OP_WORLDS, EnvGroup
from quadinspect.sim.shared import shared_arrays

GroupFactory = Callable[[np.ndarray], EnvGroup]
"""Builds the group of the given env ids (called inside the worker, after the fork)."""
PARENT_POLL_S = 1.0
"""How often (s) an idle worker checks that its parent is still alive."""
_PARENT_FDS: set[int] = set()
"""Pipe ends the parent side of every live pool in this process holds (a forked worker closes them)."""


class _Control:
    """The transport's own shared words: per-worker sequence numbers, the command, per-worker results."""

    def __init__(self, num_workers: int):
        width = max(1, os.cpu_count() or 1, num_workers)
        a = shared_arrays({"sync": ((width, 2), np.int64), "cmd": ((3,), np.int64), "result": ((width,), np.int64)})
        self.sync: np.ndarray = a["sync"]  # type: ignore[assignment]
        self.cmd: np.ndarray = a["cmd"]  # type: ignore[assignment]
        self.result: np.ndarray = a["result"]  # type: ignore[assignment]


def _close_inherited(fds: set[int]) -> None:
    for fd in fds:
        try:
            os.close(fd)
        except OSError:
            pass


def _wait_command(cmd_r: int, parent: int) -> bool:
    """Block until the parent sends a command (True) or is gone: pipe closed or reparented (False)."""
    while True:
        ready, _, _ = select.select([cmd_r], [], [], PARENT_POLL_S)
        if ready:
            return bool(os.read(cmd_r, 1))
        if os.getppid() != parent:
            return False


def _worker_main(
    make_group: GroupFactory, ids: np.ndarray, w: int, ctl: _Control, conn, pipe: tuple[int, int], inherited: set[int]
):
    """Worker process: build its envs, then serve commands until told to close (or the parent dies).

    ``pipe`` is its (command read end, done write end); ``inherited`` the parent-side pipe ends it got
    by the fork, closed first so that only the parent keeps this worker's command pipe open."""
    cmd_r, done_w = pipe
    parent = os.getppid()
    _close_inherited(inherited)
    os.environ["OMP_NUM_THREADS"] = "1"
    # Ctrl-C reaches the whole process group and `kill`/`pkill` may hit workers too: the parent decides
    # when to stop (a training run stops at its next checkpoint) and a worker ends when its pipe closes.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    sync, cmd, result = ctl.sync, ctl.cmd, ctl.result
    try:
        group = make_group(ids)
    except Exception as e:  # report construction errors to the parent instead of hanging it
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    conn.send("ready")
    while _wait_command(cmd_r, parent):
        seen = int(sync[w, 0])
        op, sense, depth = (int(x) for x in cmd)
        try:
            payload = conn.recv() if op == OP_WORLDS else None
            result[w] = group.run(op, bool(sense), bool(depth), payload)
        except Exception as e:
            conn.send(("error", f"{type(e).__name__}: {e}"))
            result[w] = -1
        sync[w, 1] = seen
        os.write(done_w, b"x")
        if op == OP_CLOSE:
            return


class _Handles:
    """The parent's ends of the workers' pipes and the processes: what :func:`_shutdown` releases."""

    def __init__(self) -> None:
        self.conns: list = []
        self.procs: list = []
        self.pipes: list[tuple[int, int]] = []  # per worker: (write end of its command pipe, read end of done)


def _shutdown(h: _Handles) -> None:
    """Close the parent's pipe ends (each worker reads end-of-file and exits), then reap the workers."""
    for fds in h.pipes:
        for fd in fds:
            _PARENT_FDS.discard(fd)
            try:
                os.close(fd)
            except OSError:
                pass
    for p in h.procs:
        p.join(timeout=2)
        if p.is_alive():
            p.kill()
            p.join(timeout=2)
    for c in h.conns:
        c.close()
    h.conns, h.procs, h.pipes = [], [], []


class WorkerPool:
    """This process steps ``groups[0]`` itself; one forked worker per further group."""

    def __init__(self, groups: list[np.ndarray], make_group: GroupFactory, num_workers: int):
        self._ctl = _Control(num_workers)
        self._h = h = _Handles()
        self.local = make_group(groups[0])
        self.worker_stops = [int(g[-1]) + 1 for g in groups[1:]]
        """End (exclusive) of each worker's env range; worker k owns [stops[k-1] or local end, stops[k])."""
        # Runs when the pool is collected, or at interpreter exit before multiprocessing joins its children.
        self._finalizer = mp_util.Finalize(self, _shutdown, args=(h,), exitpriority=100)
        ctx = mp.get_context("fork")
        for w, ids in enumerate(groups[1:]):
            parent, child = ctx.Pipe()
            cmd_r, cmd_w = os.pipe()
            done_r, done_w = os.pipe()
            inherited = _PARENT_FDS | {cmd_w, done_r}
            args = (make_group, ids, w, self._ctl, child, (cmd_r, done_w), inherited)
            p = ctx.Process(target=_worker_main, args=args, daemon=True)
            p.start()
            for fd in (cmd_r, done_w):
                os.close(fd)
            child.close()
            _PARENT_FDS.update((cmd_w, done_r))
            h.conns.append(parent)
            h.procs.append(p)
            h.pipes.append((cmd_w, done_r))
        for c in h.conns:
            msg = c.recv()
            if msg != "ready":
                self.close()
                raise RuntimeError(f"simulation worker failed to start: {msg[1]}")

    @property
    def _procs(self) -> list:
        return self._h.procs

    @property
    def _pipes(self) -> list[tuple[int, int]]:
        return self._h.pipes

    @property
    def _conns(self) -> list:
        return self._h.conns

    @property
    def num_processes(self) -> int:
        return 1 + len(self._procs)

    @property
    def processes(self) -> list:
        """The worker processes (``multiprocessing.Process``), this one not included."""
        return list(self._procs)

    def call(self, op: int, sense: bool = False, depth: bool = False, payloads: list | None = None) -> int:
        """Run ``op`` on every group (workers and this process in parallel); returns the summed results."""
        ctl = self._ctl
        sync = ctl.sync
        if self._procs:
            ctl.cmd[:] = (op, sense, depth)
            for w, (cmd_w, _) in enumerate(self._pipes):
                sync[w, 0] += 1
                try:
                    os.write(cmd_w, b"x")
                    # After the wake-up: the worker is then reading, so a payload larger than the socket
                    # buffer streams through (sent first, it blocked this send forever: a deadlock).
                    if payloads is not None:
                        self._conns[w].send(payloads[w])
                except BrokenPipeError as e:
                    code = self._procs[w].exitcode
                    raise RuntimeError(f"simulation worker {w} died (exit code {code})") from e
        total = 0 if op == OP_WORLDS else self.local.run(op, sense, depth)
        for w, (_, done_r) in enumerate(self._pipes):
            polls = 0
            while sync[w, 1] != sync[w, 0]:  # poll; yielding keeps an oversubscribed machine fair
                os.sched_yield()
                polls += 1
                if polls % 4096 == 0 and not self._procs[w].is_alive():
                    raise RuntimeError(f"simulation worker {w} died (exit code {self._procs[w].exitcode})")
            os.read(done_r, 1)
            r = int(ctl.result[w])
            if r < 0:
                raise RuntimeError(f"simulation worker failed: {self._conns[w].recv()[1]}")
            total += r
        return total

    def close(self) -> None:
        """Stop the workers: a close command, then the pipes (see :func:`_shutdown`)."""
        if self._procs:
            try:
                self.call(OP_CLOSE)
            except (RuntimeError, OSError):
                pass
        self._finalizer()
