"""Executors: where a campaign's runs go. One interface, the local process pool behind it here.

An executor has one method, ``run(requests, limit)``: it takes :class:`~.worker.RunRequest` s
and yields a :class:`~.worker.RunResult` for each as it finishes (in any order), each run
under the wall-clock ``limit`` (s). Every executor runs every run in a
:class:`~.worker.RunnerProcess` (a child process of its own ROS domain, killed at the limit),
so the campaign's code path and the per-run results are the same whichever runs them.
:class:`LocalExecutor` is ``--jobs N``: N worker processes on this machine, nothing to start.
The Ray executor (``--ray``) is :mod:`.ray_executor`, the only module that imports Ray.
"""

import os
import queue
import threading

from duaxel_control.campaign.worker import DEFAULT_FUNCTION, RunnerProcess


def domain_ids(count, base=None):
    """``count`` ROS domain ids after the caller's ``ROS_DOMAIN_ID``: base + 1, + 2, ...

    Ids wrap within 1..101, the range ROS 2 documents as safe on Linux.

    >>> domain_ids(3, base=50)
    [51, 52, 53]
    >>> domain_ids(2, base=100)
    [101, 1]
    """
    base = int(os.environ.get('ROS_DOMAIN_ID', '0')) if base is None else int(base)
    return [(base + k) % 101 + 1 for k in range(count)]


class LocalExecutor:
    """``jobs`` worker processes on this machine, fed from one queue by one thread each.

    ``function`` is the run function the workers call (``module:function``, default the
    closed loop, :func:`~.runner.run_one`); ``domains`` the ROS domain ids they lease from
    (default: :func:`domain_ids` of twice ``jobs``, so a worker replaced after a timeout never
    waits for a domain).
    """

    name = 'local'

    def __init__(self, jobs=1, *, function=DEFAULT_FUNCTION, domains=None):
        if jobs < 1:
            raise ValueError(f'jobs must be >= 1, got {jobs}')
        self.jobs = jobs
        self.function = function
        self.domains = list(domains) if domains is not None else domain_ids(2 * jobs + 2)

    def describe(self):
        """A few words for the progress bar."""
        return f'local, {self.jobs} worker process{"es" if self.jobs > 1 else ""}'

    def __enter__(self):
        """Nothing to start: the workers live as long as each :meth:`run`."""
        return self

    def __exit__(self, *exc):
        """Nothing to stop."""

    def run(self, requests, limit):
        """Yield each request's :class:`~.worker.RunResult` as it finishes."""
        requests = list(requests)
        if not requests:
            return
        todo = queue.SimpleQueue()
        for request in requests:
            todo.put(request)
        done = queue.SimpleQueue()
        stop = threading.Event()
        runners = [RunnerProcess(self.function, self.domains)
                   for _ in range(min(self.jobs, len(requests)))]
        workers = [threading.Thread(target=self._work, args=(runner, todo, done, stop, limit),
                                    daemon=True)
                   for runner in runners]
        for worker in workers:
            worker.start()
        try:
            for _ in requests:
                result = done.get()
                if isinstance(result, BaseException):
                    raise result
                yield result
        finally:
            stop.set()
            for runner in runners:
                runner.terminate()      # a run in progress is not waited for
            for _ in workers:
                todo.put(None)
            for worker in workers:
                worker.join()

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
        finally:
            runner.close()
