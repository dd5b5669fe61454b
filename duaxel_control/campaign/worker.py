"""A worker process that runs campaign runs one at a time, in a ROS domain of its own.

Both executors run every run the same way: a :class:`RunnerProcess` owns one child process
(``python -m duaxel_control.campaign.worker``) and hands it one :class:`RunRequest` at a time
over a socket pair; the child calls the run function (default :func:`~.runner.run_one`, the
closed loop). The parent enforces the per-run time limit: a run that has not answered within
it is killed with its process (``timeout``), a child that dies mid-run is a ``failed`` run with
the end of its log, and the next run starts a fresh child. Neither stops the campaign.

ROS domains: the child leases a domain id before its first run, by an exclusive ``flock`` on
``<tmp>/duaxel_ros_domains/<id>.lock`` (the first free id of the list it is given), and holds
it for its life; so no two workers on one host, of one campaign or of two, ever share a domain,
even a worker left running by a killed campaign. A child whose parent has gone (``kill -9`` of
the campaign) ends itself within a second of noticing.
"""

import argparse
from dataclasses import dataclass
import fcntl
import importlib
import math
import os
from pathlib import Path
import socket
import subprocess
import sys
import tempfile
import threading
import time
import traceback

from multiprocessing.connection import Connection

#: The run function workers call unless told otherwise (``module:function``): the closed loop.
DEFAULT_FUNCTION = 'duaxel_control.campaign.runner:run_one'
#: Wall seconds a fresh child may take to import and lease a domain.
START_TIMEOUT = 120.0
#: Lines of a dead child's log quoted in the run's error.
LOG_TAIL = 15


@dataclass(frozen=True)
class RunRequest:
    """What a worker needs for one run: its id, scenario file text, mode and plant seed."""

    run_id: str
    scenario_text: str
    mode: str
    seed: int


@dataclass(frozen=True)
class RunResult:
    """The outcome of one run.

    ``status`` ``ok`` | ``failed`` | ``timeout``, the ``error`` text (empty when ok), the run's
    ``wall_s`` (s), its ``metrics``, where it ran (``node``: host, or the Ray node id;
    ``domain``: the ROS domain) and the CPU time of its worker process over the run
    (``cpu_s``, s, every thread: what the run costs on a machine shared with others).
    """

    run_id: str
    status: str
    error: str
    wall_s: float
    metrics: dict
    node: str = ''
    domain: int = -1
    cpu_s: float = math.nan


def _lock_folder():
    return Path(tempfile.gettempdir()) / 'duaxel_ros_domains'


def lease_domain(domains, timeout=START_TIMEOUT, folder=None):
    """Lock the first free ROS domain id of ``domains``; ``(domain, open lock file)``.

    The lease lasts as long as the returned file is open (the process's life, for a worker).
    Raises ``RuntimeError`` if every id stays taken for ``timeout`` s. ``folder``: where the
    lock files are (default the host's, ``<tmp>/duaxel_ros_domains``).
    """
    folder = _lock_folder() if folder is None else Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    deadline = time.monotonic() + timeout
    while True:
        for domain in domains:
            handle = open(folder / f'{domain}.lock', 'a')
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.close()
                continue
            return domain, handle
        if time.monotonic() > deadline:
            raise RuntimeError(f'no free ROS domain among {list(domains)} for {timeout:g} s')
        time.sleep(0.2)


def resolve_function(name):
    """The callable ``module:function``."""
    module, _, function = name.partition(':')
    return getattr(importlib.import_module(module), function)


def _exit_when_orphaned(parent):
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(3)


def child_main(argv=None):
    """The child's loop: lease a domain, then run each request it is sent until ``None``."""
    parser = argparse.ArgumentParser(prog='duaxel_control.campaign.worker')
    parser.add_argument('--fd', type=int, required=True)
    parser.add_argument('--parent', type=int, required=True)
    parser.add_argument('--function', required=True)
    parser.add_argument('--domains', required=True)
    args = parser.parse_args(argv)
    threading.Thread(target=_exit_when_orphaned, args=(args.parent,), daemon=True).start()
    connection = Connection(args.fd)
    domain, _lease = lease_domain([int(d) for d in args.domains.split(',')])
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    function = resolve_function(args.function)
    connection.send(('ready', domain))
    while True:
        request = connection.recv()
        if request is None:
            return 0
        start, cpu = time.perf_counter(), time.process_time()
        try:
            metrics, status, error = function(request), 'ok', ''
        except Exception as exc:     # a run that raises is a failed run, never a dead worker
            metrics, status = {}, 'failed'
            error = ''.join(traceback.format_exception(exc)[-LOG_TAIL:]).strip()
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        connection.send(RunResult(request.run_id, status, error, wall, metrics,
                                  socket.gethostname(), domain, cpu))


class RunnerProcess:
    """One child worker process and the runs it is given, each under a wall-clock limit.

    ``function`` (``module:function``) is what the child calls with each request;
    ``domains`` the ROS domain ids it may lease. Use as a context manager, or :meth:`close`.
    """

    def __init__(self, function, domains, env=None):
        self.function = function
        self.domains = list(domains)
        self.env = env
        self._process = None
        self._connection = None
        self._log = None
        self._process_code = None
        self.domain = None

    def _start(self):
        parent, child = socket.socketpair()
        self._log = tempfile.NamedTemporaryFile(prefix='duaxel_campaign_worker_',
                                                suffix='.log', delete=False)
        command = [sys.executable, '-m', 'duaxel_control.campaign.worker',
                   '--fd', str(child.fileno()), '--parent', str(os.getpid()),
                   '--function', self.function,
                   '--domains', ','.join(map(str, self.domains))]
        env = dict(os.environ if self.env is None else self.env)
        # The child imports what this process can (the package, a test's run function).
        env['PYTHONPATH'] = os.pathsep.join(p for p in sys.path if p)
        env['MPLBACKEND'] = 'Agg'
        self._process = subprocess.Popen(command, pass_fds=(child.fileno(),), env=env,
                                         stdin=subprocess.DEVNULL, stdout=self._log,
                                         stderr=subprocess.STDOUT)
        child.close()
        self._connection = Connection(os.dup(parent.fileno()))
        parent.close()
        if not self._connection.poll(START_TIMEOUT):
            tail = self._tail()
            self._kill()
            raise RuntimeError(f'campaign worker did not start within {START_TIMEOUT:g} s'
                               + (f':\n{tail}' if tail else ''))
        try:
            _, self.domain = self._connection.recv()
        except (EOFError, OSError):
            tail = self._tail()
            self._kill()
            raise RuntimeError(f'campaign worker died on start-up:\n{tail}') from None

    def start(self):
        """Start the child now if it is not running (else :meth:`run` starts it).

        Raises ``RuntimeError`` if it does not start.
        """
        if self._process is None:
            self._start()

    def run(self, request, limit):
        """Run ``request`` (a :class:`~.runner.RunRequest`); its :class:`RunResult`.

        ``limit`` is the run's wall-clock limit (s) from when the child receives it.
        """
        if self._process is None:
            try:
                self._start()
            except RuntimeError as error:
                return RunResult(request.run_id, 'failed', str(error), 0.0, {})
        start = time.perf_counter()
        ended = False        # the child closed its end: it died (or is dying) mid-run
        try:
            self._connection.send(request)
            if self._connection.poll(limit):
                return self._connection.recv()
        except (EOFError, OSError):
            ended = True
        wall = time.perf_counter() - start
        if ended:
            try:
                self._process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                pass
        alive = self._process.poll() is None
        tail = self._tail()
        self._kill()
        if alive and not ended:
            return RunResult(request.run_id, 'timeout',
                             f'no result within the run time limit ({limit:g} s): killed',
                             wall, {}, socket.gethostname(), self.domain or -1)
        return RunResult(request.run_id, 'failed',
                         f'worker process died (exit code {self._process_code}) during the run'
                         + (f'; its last output:\n{tail}' if tail else ''),
                         wall, {}, socket.gethostname(), self.domain or -1)

    def _tail(self):
        if self._log is None:
            return ''
        try:
            lines = Path(self._log.name).read_text(errors='replace').splitlines()
        except OSError:
            return ''
        return '\n'.join(lines[-LOG_TAIL:])

    def _kill(self):
        self._process_code = None
        if self._process is not None:
            if self._process.poll() is None:
                self._process.kill()
            self._process_code = self._process.wait()
        self._process = None
        if self._connection is not None:
            self._connection.close()
        self._connection = None
        if self._log is not None:
            self._log.close()
            Path(self._log.name).unlink(missing_ok=True)
        self._log = None

    def terminate(self):
        """Kill the child now, from any thread: a :meth:`run` waiting on it returns failed."""
        process = self._process
        if process is not None and process.poll() is None:
            process.kill()

    def close(self):
        """Ask the child to finish, kill it if it does not within 5 s (idempotent)."""
        if self._process is not None:
            try:
                self._connection.send(None)
                self._process.wait(timeout=5.0)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self._kill()

    def __enter__(self):
        """Run inside a ``with`` block; :meth:`close` on exit."""
        return self

    def __exit__(self, *exc):
        """Close the child."""
        self.close()


if __name__ == '__main__':
    # Through the package, so that what the child pickles (RunResult) names its module.
    from duaxel_control.campaign.worker import child_main as main
    sys.exit(main())
