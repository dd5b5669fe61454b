"""The Ray executor (``--ray local|auto|ADDRESS``): one Ray task per run, streamed back.

The only module that imports Ray. ``local`` starts a Ray instance for the campaign
(``ray.init(address='local')``, so a stale ``ray_current_cluster`` file of a dead cluster is
never joined) and stops it after; ``auto`` and an address (``ray://host:10001`` or
``host:6379``) join a running cluster as ``ray.init`` means them, and leave it running.

Each run is one task (one CPU, ``SPREAD`` over the nodes), returned as it finishes
(``ray.wait``); on entering, one task per CPU starts the Ray worker processes and their
campaign workers, so the runs do not pay for it. A task runs its run exactly as the local
executor does: in a :class:`~.worker.RunnerProcess` that the task's Ray worker process keeps
for the tasks after it, so every run is in a child process of its own leased ROS domain and
killed at the time limit; the result names the Ray node it ran on. A task lost with its node
(or its Ray worker) is retried by Ray (``max_retries``); one that still does not come back is
left out of the results, so ``--resume`` runs it again.

Loopback: on this machine (``local``, or an address on 127.0.0.0/8) every Ray socket stays on
127.0.0.1 (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` and ``_node_ip_address='127.0.0.1'``);
Ray's default would be the machine's outward address.
"""

from dataclasses import replace
import os
import sys

from duaxel_control.campaign.worker import DEFAULT_FUNCTION, RunnerProcess
from duaxel_control.sim.domains import worker_domains

#: Times Ray resubmits a task whose node or worker process died.
MAX_RETRIES = 3
#: Seconds between two looks at the in-flight tasks.
WAIT_INTERVAL = 1.0

_RUNNERS = {}


def _runner(function, domains):
    key = (function, tuple(domains))
    if key not in _RUNNERS:
        _RUNNERS[key] = RunnerProcess(function, domains)
    return _RUNNERS[key]


def _warm_worker(function, domains):
    """A Ray task that starts this Ray worker's :class:`RunnerProcess` ahead of the runs."""
    _runner(function, domains).start()


def _run_in_worker(request, limit, function, domains):
    """The body of a Ray task: the run in this Ray worker's :class:`RunnerProcess`."""
    import ray

    result = _runner(function, domains).run(request, limit)
    node = ray.get_runtime_context().get_node_id()
    return replace(result, node=node)


def _on_loopback(address):
    host = address.split('://')[-1].rsplit(':', 1)[0]
    return address == 'local' or host.startswith('127.') or host == 'localhost'


class RayExecutor:
    """Runs on Ray; see the module docstring.

    ``address``: ``'local'``, ``'auto'`` or a cluster address. ``cpus``: the CPUs of a
    ``local`` instance (default: the machine's). ``domains``: the ROS domain ids each host's
    workers lease from (default: :func:`~duaxel_control.sim.domains.worker_domains` of twice
    the cluster's CPUs, at most 100). ``function``: the run function (``module:function``).
    """

    name = 'ray'

    def __init__(self, address='local', *, cpus=None, domains=None, function=DEFAULT_FUNCTION):
        self.address = address
        self.cpus = cpus
        self.domains = None if domains is None else list(domains)
        self.function = function
        self._started = False
        self._task = None

    def describe(self):
        """A few words for the progress bar."""
        return f'ray {self.address}'

    def __enter__(self):
        """Start or join Ray."""
        loopback = _on_loopback(self.address)
        if loopback:
            # Read when Ray is imported (ray_constants.ENABLE_RAY_CLUSTER), and inherited by
            # every Ray process this one starts.
            os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = '0'
        import ray
        from ray._private import ray_constants

        if loopback and ray_constants.ENABLE_RAY_CLUSTER:
            ray_constants.ENABLE_RAY_CLUSTER = False    # Ray was imported before the variable
        if not ray.is_initialized():
            options = dict(address=self.address, include_dashboard=False,
                           log_to_driver=False, configure_logging=False)
            if loopback:
                options['_node_ip_address'] = '127.0.0.1'
            if self.address == 'local':
                options['num_cpus'] = self.cpus or os.cpu_count()
            # Workers import the package as the driver does.
            options['runtime_env'] = {'env_vars': {
                'PYTHONPATH': os.pathsep.join(p for p in sys.path if p),
                'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}}
            ray.init(**options)
            self._started = True
        self._task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False,
                                scheduling_strategy='SPREAD')(_run_in_worker)
        cpus = int(ray.cluster_resources().get('CPU', 1))
        if self.domains is None:
            self.domains = worker_domains(min(100, 2 * cpus + 2))
        # One worker process per CPU, each with its campaign worker started: the first runs
        # then pay no start-up (it is the executor's, as Ray's own start is).
        warm = ray.remote(num_cpus=1, scheduling_strategy='SPREAD')(_warm_worker)
        ray.get([warm.remote(self.function, self.domains) for _ in range(cpus)])
        return self

    def __exit__(self, *exc):
        """Stop Ray if this executor started it."""
        import ray

        if self._started:
            ray.shutdown()
            self._started = False

    def run(self, requests, limit):
        """Yield each request's :class:`~.worker.RunResult` as its task finishes."""
        import ray
        from ray.exceptions import RayError

        pending = {self._task.remote(request, limit, self.function, self.domains): request
                   for request in requests}
        lost = []
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=WAIT_INTERVAL)
                for ref in ready:
                    request = pending.pop(ref)
                    try:
                        yield ray.get(ref)
                    except RayError as error:
                        # Lost after its retries (node gone): not a result; --resume re-runs it.
                        lost.append(request.run_id)
                        print(f'campaign: {request.run_id}: lost on Ray ({type(error).__name__}'
                              '); not recorded, --resume runs it again', file=sys.stderr)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
        self.lost = lost
