"""Worker transport: forked processes that each step one :class:`~quadinspect.sim.envgroup.EnvGroup`.

Commands travel through shared memory (``sync[w, 0]`` is bumped, ``cmd`` holds op and flags) with one
byte on a pipe to wake the worker; completion is ``sync[w, 1]`` catching up, which the parent polls:
waking a blocked process cost ~0.9 ms per step on this kind of VM, polling costs nothing, and the
worker's own wake-up hides behind the parent's share of the envs. Payloads (new worlds) and errors
go over a multiprocessing pipe.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Callable

import numpy as np

from quadinspect.sim.envgroup import OP_CLOSE, OP_WORLDS, EnvGroup
from quadinspect.sim.shared import shared_arrays

GroupFactory = Callable[[np.ndarray], EnvGroup]
"""Builds the group of the given env ids (called inside the worker, after the fork)."""


class _Control:
    """The transport's own shared words: per-worker sequence numbers, the command, per-worker results."""

    def __init__(self, num_workers: int):
        width = max(1, os.cpu_count() or 1, num_workers)
        a = shared_arrays({"sync": ((width, 2), np.int64), "cmd": ((3,), np.int64), "result": ((width,), np.int64)})
        self.sync: np.ndarray = a["sync"]  # type: ignore[assignment]
        self.cmd: np.ndarray = a["cmd"]  # type: ignore[assignment]
        self.result: np.ndarray = a["result"]  # type: ignore[assignment]


def _worker_main(make_group: GroupFactory, ids: np.ndarray, w: int, ctl: _Control, conn, cmd_r: int, done_w: int):
    """Worker process: build its envs, then serve commands until told to close (or the parent dies)."""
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
    seen = 0
    while True:
        if not os.read(cmd_r, 1):
            return  # parent closed the pipe: it is gone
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


class WorkerPool:
    """This process steps ``groups[0]`` itself; one forked worker per further group."""

    def __init__(self, groups: list[np.ndarray], make_group: GroupFactory, num_workers: int):
        self._ctl = _Control(num_workers)
        self._conns: list = []
        self._procs: list = []
        self._pipes: list[tuple[int, int]] = []  # per worker: (write end of its command pipe, read end of done)
        self.local = make_group(groups[0])
        self.worker_stops = [int(g[-1]) + 1 for g in groups[1:]]
        """End (exclusive) of each worker's env range; worker k owns [stops[k-1] or local end, stops[k])."""
        ctx = mp.get_context("fork")
        for w, ids in enumerate(groups[1:]):
            parent, child = ctx.Pipe()
            cmd_r, cmd_w = os.pipe()
            done_r, done_w = os.pipe()
            args = (make_group, ids, w, self._ctl, child, cmd_r, done_w)
            p = ctx.Process(target=_worker_main, args=args, daemon=True)
            p.start()
            os.close(cmd_r)
            os.close(done_w)
            self._conns.append(parent)
            self._procs.append(p)
            self._pipes.append((cmd_w, done_r))
        for c in self._conns:
            msg = c.recv()
            if msg != "ready":
                self.close()
                raise RuntimeError(f"simulation worker failed to start: {msg[1]}")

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
                if payloads is not None:
                    self._conns[w].send(payloads[w])
                sync[w, 0] += 1
                try:
                    os.write(cmd_w, b"x")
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
        """Stop the workers."""
        if self._procs:
            try:
                self.call(OP_CLOSE)
            except (RuntimeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=2)
            if p.is_alive():
                p.kill()
        for fds in self._pipes:
            for fd in fds:
                os.close(fd)
        self._conns, self._procs, self._pipes = [], [], []
