"""Executors: where a campaign's runs go. One interface, the local process pool behind it here.

An executor has one method, ``run(requests, limit)``: it takes :class:`~.worker.RunRequest` s
and yields a :class:`~.worker.RunResult` for each as it finishes (in any order), each run
under the wall-clock ``limit`` (s). Every executor runs every run in a
:class:`~.worker.RunnerProcess` (a child process of its own ROS domain, killed at the limit),
so the campaign's code path and the per-run results are the same whichever runs them.
:class:`LocalExecutor` is ``--jobs N``: N worker processes on this machine, nothing to start
(they live as long as the executor's ``with`` block, so a tuning run's trials share them).
The Ray executor (``--ray``) is :mod:`.ray_executor`, the only module that imports Ray.
"""

import queue
import threading

from duaxel_control.campaign.worker import DEFAULT_FUNCTION, RunnerProcess
from duaxel_control.sim.domains import worker_domains


class LocalExecutor:
    """``jobs`` worker processes on this machine, fed from one queue by one thread each.

    ``function`` is the run function the workers call (``module:function``, default the
    closed loop, :func:`~.runner.run_one`); ``domains`` the ROS domain ids they lease from
    (default: :func:`~duaxel_control.sim.domains.worker_domains` of twice ``jobs``, so a worker
    replaced after a timeout never waits for a domain).
    """

    name = 'local'

    def __init__(self, jobs=1, *, function=DEFAULT_FUNCTION, domains=None):
        if jobs < 1:
            raise ValueError(f'jobs must be >= 1, got {jobs}')
        self.jobs = jobs
        self.function = function
        self.domains = list(domains) if domains is not None else worker_domains(2 * jobs + 2)
        self._runners = None

    def describe(self):
        """A few words for the progress bar."""
        return f'local, {self.jobs} worker process{"es" if self.jobs > 1 else ""}'

    def __enter__(self):
        """Start the worker processes (in parallel); they serve every :meth:`run` until exit."""
        self._runners = [RunnerProcess(self.function, self.domains) for _ in range(self.jobs)]
        starters = [threading.Thread(target=self._start, args=(runner,), daemon=True)
                    for runner in self._runners]
        for starter in starters:
            starter.start()
        for starter in starters:
            starter.join()
        return self

    def __exit__(self, *exc):
        """Stop the worker processes."""
        for runner in self._runners or ():
            runner.close()
        self._runners = None

    @staticmethod
    def _start(runner):
        try:
            runner.start()
        except RuntimeError:
            pass            # the first run says so (a failed run with the reason)

    def run(self, requests, limit):
        """Yield each request's :class:`~.worker.RunResult` as it finishes.

        Inside a ``with`` block the executor's worker processes serve the runs; outside it,
        workers are started for this call and stopped after it.
        """
        requests = list(requests)
        if not requests:
            return
        todo = queue.SimpleQueue()
        for request in requests:
            todo.put(request)
        done = queue.SimpleQueue()
        stop = threading.Event()
        own = self._runners is None
        runners = ([RunnerProcess(self.function, self.domains) for _ in range(self.jobs)]
                   if own else self._runners)[:len(requests)]
        workers = [threading.Thread(target=self._work, args=(runner, todo, done, stop, limit),
                                    daemon=True)
                   for runner in runners]
        for worker in workers:
            worker.start()
        finished = 0
        try:
            for _ in requests:
                result = done.get()
                if isinstance(result, BaseException):
                    raise result
                finished += 1
                yield result
        finally:
            stop.set()
            if finished < len(requests):
                for runner in runners:
                    runner.terminate()      # a run in progress is not waited for
            for _ in workers:
                todo.put(None)
            for worker in workers:
                worker.join()
            if own or finished < len(requests):
                for runner in runners:
                    runner.close()

    @staticmethod
    def _work(runner, todo, done, stop, limit):
        try:
            while not stop.is_set():
                request = todo.get()
                if request is None or stop.is_set():
                    break
                done.put(runner.run(request, limit))
        except BaseException as error:   # pragma: no cover - reported to the caller
            done.put(error)
