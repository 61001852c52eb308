"""Worker processes that are never left behind, and a worker that dies costs only its task.

:func:`run_tasks` runs plain-data tasks through ``fn`` on ``n_workers`` long-lived worker
processes (the ``forkserver`` context, ``spawn`` where there is none), one task per worker
at a time, each worker with its own pipe, so the main process always knows which task each
worker holds:

* a worker that dies while holding a task (a segfault in a native library, the OOM killer,
  ``os._exit``) is reported through ``on_crash(task, Crash)`` with its signal or exit code,
  and a fresh worker takes the next task; the other workers carry on;
* SIGINT (Ctrl-C, to the whole process group from a terminal) or SIGTERM (to the main
  process: a scheduler, a CI timeout, ``kill``) stop the dispatch at once: the tasks in
  flight are abandoned (their results, if any arrive, are dropped), every worker is sent
  SIGTERM and, if still alive after ``grace_s`` seconds, SIGKILL; a second SIGINT/SIGTERM
  sends SIGKILL at once. :func:`run_tasks` then returns with ``interrupted`` set;
* a worker whose main process disappears without cleaning up (SIGKILL of the main
  process) notices at once (a pipe whose only write end the main process holds reaches its
  end) and exits.

Workers ignore SIGINT (the main process decides) and keep SIGTERM's default (die), except
while ``fn`` itself installs handlers (``testbed.sim.runner.run_scenario`` ends its run at
the next control instant on SIGINT/SIGTERM and returns status "interrupted"; the stopping
pool then tells the worker to exit, or kills it after ``grace_s``).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
import time
import traceback
from typing import Any, Callable, Sequence

GRACE_S = 5.0
"""Seconds a worker gets after SIGTERM before SIGKILL, when the pool stops."""
_POLL_S = 0.2


@dataclasses.dataclass(frozen=True)
class Crash:
    """How a worker died while holding a task."""

    pid: int
    exit_code: int | None          # os-level exit status (None: unknown)
    signal: int | None             # the signal that killed it, or None

    @property
    def signal_name(self) -> str | None:
        if self.signal is None:
            return None
        try:
            return signal.Signals(self.signal).name
        except ValueError:
            return f"signal {self.signal}"

    def describe(self) -> str:
        if self.signal is not None:
            return f"worker {self.pid} killed by signal {self.signal} ({self.signal_name})"
        if self.exit_code is not None:
            return f"worker {self.pid} exited with code {self.exit_code} without returning a result"
        return f"worker {self.pid} died without returning a result"

    def as_dict(self) -> dict:
        return {"pid": self.pid, "signal": self.signal, "signal_name": self.signal_name,
                "exit_code": self.exit_code}


@dataclasses.dataclass
class Outcome:
    done: int = 0                  # results returned
    crashed: int = 0               # tasks whose worker died
    abandoned: int = 0             # tasks in flight when the pool stopped
    interrupted: str | None = None  # "SIGINT" / "SIGTERM" when a signal stopped the pool
    forced: bool = False           # a second signal: workers were killed without grace


def mp_context():
    import multiprocessing as mp

    try:
        return mp.get_context("forkserver")
    except ValueError:
        return mp.get_context("spawn")


# ------------------------------------------------------------------------------ worker side

def _watch_main(lifeline) -> None:
    """Exit when the main process is gone: it holds the only write end of ``lifeline`` and
    never writes, so a read returns only at its end (EOF), when the main process exits or
    dies. (Not the parent pid: with forkserver the parent is the fork server, which every
    worker keeps alive.)"""
    try:
        lifeline.recv()
    except (EOFError, OSError):
        pass
    os._exit(1)


def _worker_main(conn, lifeline, fn: Callable[[Any], Any], env: dict[str, str]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for k, v in env.items():
        os.environ.setdefault(k, v)
    threading.Thread(target=_watch_main, args=(lifeline,), daemon=True).start()
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        try:
            msg = ("ok", fn(task))
        except BaseException:                # noqa: BLE001 - reported to the main process
            msg = ("raised", traceback.format_exc())
        try:
            conn.send(msg)
        except (OSError, EOFError):
            return


# -------------------------------------------------------------------------------- main side

class _Signals:
    """SIGINT/SIGTERM handlers of the main process while the pool runs (main thread only):
    the first signal sets ``stop``, a second sets ``force``."""

    def __init__(self) -> None:
        self.stop: str | None = None
        self.force = False
        self._old: dict = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handler)
        return self

    def _handler(self, signum, frame) -> None:
        if self.stop is None:
            self.stop = signal.Signals(signum).name
        else:
            self.force = True

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


@dataclasses.dataclass
class _Worker:
    proc: Any
    conn: Any
    lifeline: Any = None           # write end kept open (never written) while the main process lives
    task: Any = None
    busy: bool = False


def run_tasks(tasks: Sequence[Any], fn: Callable[[Any], Any], n_workers: int,
              on_result: Callable[[Any, Any], None], on_crash: Callable[[Any, Crash], None],
              on_raise: Callable[[Any, str], None] | None = None, *, env: dict[str, str] | None = None,
              on_start: Callable[[Any], None] | None = None, grace_s: float = GRACE_S,
              log: Callable[[str], None] = lambda msg: None) -> Outcome:
    """Run ``fn(task)`` for every task on worker processes; see the module docstring.

    ``fn`` must be importable by name (it is pickled by reference). ``on_result(task, result)``
    gets each returned value, ``on_crash(task, crash)`` each task whose worker died,
    ``on_raise(task, traceback_text)`` each task whose ``fn`` raised (default: re-raise here).
    ``env``: environment variables set in each worker (``setdefault``) before ``fn`` runs;
    ``on_start(task)`` is called as a task is handed to a worker."""
    from multiprocessing.connection import wait

    out = Outcome()
    todo = list(tasks)
    todo.reverse()                           # pop() from the end = plan order
    if not todo:
        return out
    ctx = mp_context()
    env = dict(env or {})
    workers: list[_Worker] = []

    def start() -> _Worker:
        parent, child = ctx.Pipe(duplex=True)
        life_r, life_w = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_worker_main, args=(child, life_r, fn, env), daemon=True, name="testbed-worker")
        p.start()
        child.close()
        life_r.close()
        w = _Worker(p, parent, life_w)
        workers.append(w)
        return w

    def dispatch(w: _Worker) -> None:
        w.task = todo.pop()
        w.busy = True
        if on_start is not None:
            on_start(w.task)
        w.conn.send(w.task)

    with _Signals() as sig:
        try:
            for _ in range(max(1, min(n_workers, len(todo)))):
                dispatch(start())
            while any(w.busy for w in workers) and sig.stop is None:
                ready = wait([w.conn for w in workers if w.busy] + [w.proc.sentinel for w in workers if w.busy],
                             timeout=_POLL_S)
                for w in list(workers):
                    if sig.stop is not None:
                        break
                    if not w.busy or (w.conn not in ready and w.proc.sentinel not in ready):
                        continue
                    msg = None
                    try:
                        if w.conn.poll():
                            msg = w.conn.recv()
                    except (EOFError, OSError):
                        msg = None           # the pipe closed: the worker is gone
                    task, w.task, w.busy = w.task, None, False
                    if msg is None:          # died holding the task
                        w.proc.join(5)
                        code = w.proc.exitcode
                        crash = Crash(w.proc.pid, None if code is None or code < 0 else code,
                                      -code if code is not None and code < 0 else None)
                        out.crashed += 1
                        log(f"{crash.describe()}; starting a fresh worker")
                        _close(w)
                        workers.remove(w)
                        on_crash(task, crash)
                        if todo and sig.stop is None:
                            dispatch(start())
                        continue
                    kind, value = msg
                    out.done += 1
                    if kind == "ok":
                        on_result(task, value)
                    elif on_raise is not None:
                        on_raise(task, value)
                    else:
                        raise RuntimeError(f"a worker raised:\n{value}")
                    if todo and sig.stop is None:
                        dispatch(w)
        except BaseException:
            _stop_all(workers, sig, 0.0, log)
            raise
        if sig.stop is not None:
            out.interrupted = sig.stop
            out.abandoned = sum(w.busy for w in workers)
            log(f"{sig.stop}: stopping; {out.abandoned} run(s) in flight abandoned")
        _stop_all(workers, sig, grace_s if sig.stop is not None else 10.0, log)
        out.forced = sig.force
    return out


def _close(w: _Worker) -> None:
    for c in (w.conn, w.lifeline):
        try:
            if c is not None:
                c.close()
        except OSError:
            pass


def _stop_all(workers: list[_Worker], sig: _Signals, grace_s: float, log) -> None:
    """End every worker: idle ones get None (exit), busy ones SIGTERM; whoever is left after
    ``grace_s`` (or at once on ``sig.force``) gets SIGKILL; all are joined."""
    for w in workers:
        try:
            if w.busy:
                os.kill(w.proc.pid, signal.SIGTERM)
            w.conn.send(None)
        except (OSError, ValueError):
            pass
    deadline = time.monotonic() + grace_s
    while any(w.proc.is_alive() for w in workers) and time.monotonic() < deadline and not sig.force:
        time.sleep(0.05)
    left = [w for w in workers if w.proc.is_alive()]
    if left:
        log(f"killing {len(left)} worker(s) that did not stop" + (" (second signal)" if sig.force else ""))
    for w in left:
        try:
            w.proc.kill()
        except OSError:
            pass
    for w in workers:
        w.proc.join(5)
        _close(w)
    workers.clear()


class WorkerCrashed(RuntimeError):
    """A worker of :func:`pmap` died while running its call."""


def _star(task):
    _, fn, args = task
    return fn(*args)


def pmap(fn: Callable[..., Any], arg_tuples: Sequence[tuple], n_workers: int,
         on_each: Callable[[int], None] | None = None, **kw) -> list:
    """``[fn(*a) for a in arg_tuples]`` on worker processes (:func:`run_tasks`), results in
    order; ``on_each(n_done)`` after each result (progress). A call that raises re-raises here (RuntimeError with the worker's traceback), a
    worker that dies raises WorkerCrashed, SIGINT/SIGTERM raise KeyboardInterrupt; in every
    case all workers are stopped first."""
    results: list = [None] * len(arg_tuples)
    tasks = [(i, fn, tuple(a)) for i, a in enumerate(arg_tuples)]

    done = [0]

    def on_result(task, value):
        results[task[0]] = value
        done[0] += 1
        if on_each is not None:
            on_each(done[0])

    def on_crash(task, crash: Crash):
        raise WorkerCrashed(f"{getattr(fn, '__name__', fn)}{task[2]!r}: {crash.describe()}")

    def on_raise(task, tb: str):
        raise RuntimeError(f"{getattr(fn, '__name__', fn)}{task[2]!r} raised in a worker:\n{tb}")

    out = run_tasks(tasks, _star, n_workers, on_result, on_crash, on_raise, **kw)
    if out.interrupted:
        raise KeyboardInterrupt(out.interrupted)
    return results
