"""
The design worker's process and its supervisor (no ROS, no design here).

:class:`DesignWorker` runs jobs (the shaper node's designs) in one process
of its own, started as ``python -c`` in a session of its own, fed over a
socket, and supervised by a thread of the node that

- replaces the process at once when it dies (the job that was running fails
  with :class:`WorkerDied`; the next one runs in the new process);
- makes it die with the node: the worker sets ``PR_SET_PDEATHSIG`` (Linux:
  SIGKILL when the thread that started it ends, even after a SIGKILL of the
  node) and runs a watchdog thread that ends it when its parent changes;
- keeps it out of the terminal's process group and ignoring SIGINT (Ctrl-C
  goes to the node, which ends the worker);
- ends it without waiting for a running job when the node shuts down.
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool
import ctypes
from multiprocessing import Pipe
from multiprocessing.connection import Connection, wait as wait_any
import os
import signal
import socket
import subprocess
import sys
import threading
import time

#: Address-space limit of the worker process (bytes): a design too large
#: for the machine fails there with MemoryError instead of starving it.
WORKER_MEMORY = 8 * 2 ** 30

# the worker process runs this (python -c), with the package on its path
_WORKER_MAIN = ('import signal, sys; '
                'signal.signal(signal.SIGINT, signal.SIG_IGN); '
                'from shaper_ros.nodes.worker_process import serve_main; '
                'sys.exit(serve_main())')
_PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__))))


class WorkerDied(BrokenProcessPool):
    """The worker process died while it ran a job (or before it could)."""


def _exit_when_orphaned(parent: int) -> None:
    """Make this process die with ``parent`` (run first in the worker)."""
    if sys.platform.startswith('linux'):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)   # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    # the parent may have died before prctl: the watchdog sees it at once
    threading.Thread(target=watch, name='orphan-watchdog',
                     daemon=True).start()


def _limit_memory() -> None:
    try:
        import resource
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard == resource.RLIM_INFINITY or hard > WORKER_MEMORY:
            resource.setrlimit(resource.RLIMIT_AS, (WORKER_MEMORY, hard))
    except (ImportError, ValueError, OSError):
        pass


def _serve(conn) -> None:
    """Run jobs from ``conn`` until it closes (the worker's main loop)."""
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        fn, args, kwargs = job
        try:
            out = ('ok', fn(*args, **kwargs))
        except BaseException as exc:  # noqa: B902 - sent back to the caller
            out = ('error', exc)
        try:
            conn.send(out)
        except (EOFError, OSError):
            return
        except Exception as exc:  # noqa: B902 - e.g. an unpicklable result
            conn.send(('error', RuntimeError(
                f'result could not be sent: {type(exc).__name__}: {exc}')))


def serve_main(argv: list[str] | None = None) -> int:
    """
    Run the worker process: serve jobs on socket FD for PARENT_PID.

    Started by :class:`DesignWorker` in a session of its own (a terminal's
    Ctrl-C goes to the node's process group only), it ignores SIGINT, dies
    with its parent, limits its memory and serves jobs on the socket FD.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    fd, parent = (int(v) for v in (argv or sys.argv[1:])[:2])
    _exit_when_orphaned(parent)
    _limit_memory()
    _serve(Connection(fd))
    return 0


def _exit_text(code: int | None) -> str:
    if code is None:
        return 'still running'
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit status {code}'


class DesignWorker(Executor):
    """
    One supervised worker process (an Executor: ``submit``, ``shutdown``).

    Jobs run one at a time, in order.  A supervisor thread starts the
    process, sends it the jobs, and starts a new process at once when the
    old one dies; the job that was running then fails with
    :class:`WorkerDied`.  The supervisor thread also creates every worker
    process: ``PR_SET_PDEATHSIG`` fires when the creating thread ends, and
    this thread lives as long as the worker is wanted.

    Attributes
    ----------
    restarts : int
        Processes started after the first one (deaths replaced).

    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._jobs: deque = deque()
        self._closing = False           # no new jobs; finish the queued ones
        self._kill = False              # end now, running job or not
        self._process: subprocess.Popen | None = None
        self._conn = None
        self._exited = None             # pidfd: readable once it exits
        self._pid: int | None = None
        self._born = 0.0
        self._quick_deaths = 0
        self.restarts = 0
        self._wake_r, self._wake_w = Pipe(duplex=False)
        self._started = threading.Event()
        self._thread = threading.Thread(target=self._supervise,
                                        name='design-worker', daemon=True)
        self._thread.start()

    @property
    def pid(self) -> int | None:
        """Return the process id of the current worker process (or None)."""
        with self._lock:
            return self._pid

    def wait_ready(self, timeout: float = 30.0) -> bool:
        """Wait until a worker process has been started."""
        return self._started.wait(timeout)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Queue ``fn(*args, **kwargs)`` for the worker process."""
        future: Future = Future()
        with self._lock:
            if self._closing or self._kill:
                raise RuntimeError('cannot schedule new futures after '
                                   'shutdown')
            self._jobs.append((future, fn, args, kwargs))
        self._poke()
        return future

    def shutdown(self, wait: bool = True, *,
                 cancel_futures: bool = False) -> None:
        """
        Stop the worker.

        ``wait=True`` without ``cancel_futures`` runs the queued jobs first;
        otherwise queued jobs are cancelled and the process is ended now,
        without waiting for a running design (which fails with
        :class:`WorkerDied`).  The process is gone when this returns.
        """
        with self._lock:
            self._closing = True
            if cancel_futures or not wait:
                self._kill = True
                jobs = list(self._jobs)
                self._jobs.clear()
            else:
                jobs = []
        for future, *_ in jobs:
            future.cancel()
        self._poke()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=None if wait and not self._kill
                              else 5.0)

    def terminate(self) -> None:
        """End the worker now (queued jobs cancelled, running one failed)."""
        self.shutdown(wait=False, cancel_futures=True)

    # -- supervisor ----------------------------------------------------------
    def _poke(self) -> None:
        try:
            self._wake_w.send_bytes(b'.')
        except OSError:
            pass

    def _start_process(self) -> None:
        mine, theirs = socket.socketpair()
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(
            p for p in (_PACKAGE_ROOT, env.get('PYTHONPATH')) if p)
        try:
            process = subprocess.Popen(
                [sys.executable, '-c', _WORKER_MAIN, str(theirs.fileno()),
                 str(os.getpid())],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
                start_new_session=True, env=env)
        finally:
            theirs.close()
        try:
            exited = os.pidfd_open(process.pid)
        except (AttributeError, OSError):
            exited = None
        with self._lock:
            if self._started.is_set():
                self.restarts += 1
            self._process, self._pid = process, process.pid
            self._conn = Connection(mine.detach())
            self._exited = exited
            self._born = time.monotonic()
        self._started.set()

    def _try_start(self) -> bool:
        """Start a process; on failure fail the queued jobs and back off."""
        try:
            self._start_process()
            return True
        except Exception as exc:  # noqa: B902 - reported to every job
            text = f'the design worker could not be started: {exc}'
        with self._lock:
            jobs = list(self._jobs)
            self._jobs.clear()
        for future, *_ in jobs:
            if future.set_running_or_notify_cancel():
                future.set_exception(WorkerDied(text))
        wait_any([self._wake_r], timeout=1.0)
        return False

    def _next_job(self):
        with self._lock:
            while self._jobs:
                job = self._jobs.popleft()
                if job[0].set_running_or_notify_cancel():
                    return job
        return None

    def _supervise(self) -> None:
        current = None
        try:
            while True:
                with self._lock:
                    if self._kill or (self._closing and not self._jobs
                                      and current is None):
                        break
                if self._process is None and not self._try_start():
                    continue
                if current is None:
                    current = self._next_job()
                    if current is not None:
                        try:
                            self._conn.send(current[1:])
                        except (OSError, EOFError):
                            pass            # dead: seen below
                        except Exception as exc:  # noqa: B902 - unpicklable
                            current[0].set_exception(exc)
                            current = None
                            continue
                watched = [self._conn, self._wake_r]
                if self._exited is not None:
                    watched.append(self._exited)
                # without a pidfd, look at the process twice a second
                ready = wait_any(watched, timeout=None if self._exited
                                 is not None else 0.5)
                if self._wake_r in ready:
                    while self._wake_r.poll():
                        self._wake_r.recv_bytes()
                if self._conn in ready:
                    try:
                        kind, value = self._conn.recv()
                    except (EOFError, OSError):
                        kind, value = None, None     # the process is gone
                    except Exception as exc:  # noqa: B902 - unpicklable
                        kind, value = 'error', exc
                    if kind is None:
                        current = self._died(current)
                        continue
                    if current is not None:
                        if kind == 'ok':
                            current[0].set_result(value)
                        else:
                            current[0].set_exception(value)
                        current = None
                        continue
                if (self._exited is not None and self._exited in ready) \
                        or self._process.poll() is not None:
                    current = self._died(current)
        finally:
            self._stop_process(current)

    def _forget(self) -> subprocess.Popen:
        """Close our ends of the current process; return it."""
        process = self._process
        self._conn.close()
        if self._exited is not None:
            os.close(self._exited)
        with self._lock:
            self._process, self._pid = None, None
            self._conn = self._exited = None
        return process

    def _died(self, current):
        """Fail the running job, forget the dead process; return None."""
        process = self._process
        try:
            code = process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:     # a closed socket, yet alive
            process.kill()
            code = process.wait()
        self._forget()
        what = (f'the design worker (pid {process.pid}) died '
                f'({_exit_text(code)})')
        if current is not None:
            current[0].set_exception(WorkerDied(what))
        # a worker that dies at once again and again must not spin
        quick = time.monotonic() - self._born < 1.0
        self._quick_deaths = self._quick_deaths + 1 if quick else 0
        if self._quick_deaths >= 3:
            wait_any([self._wake_r],
                     timeout=min(2.0 ** (self._quick_deaths - 3), 5.0))
        return None

    def _stop_process(self, current) -> None:
        if self._process is not None:
            process = self._process
            if process.poll() is None and not self._kill:
                try:
                    self._conn.send(None)
                    process.wait(timeout=2.0)
                except (OSError, EOFError, subprocess.TimeoutExpired):
                    pass
            if process.poll() is None:
                process.kill()
            try:
                process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                pass
            self._forget()
        if current is not None and not current[0].done():
            current[0].set_exception(WorkerDied(
                'the design worker was stopped (shutdown)'))
        with self._lock:
            jobs = list(self._jobs)
            self._jobs.clear()
        for future, *_ in jobs:
            future.cancel()


__all__ = ['DesignWorker', 'serve_main', 'WorkerDied', 'WORKER_MEMORY']
