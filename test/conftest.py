"""Test-wide ROS 2 environment: loopback-only DDS, a domain of this run's own, one context.

Two things keep the suite from ever hanging in DDS teardown (destroying the last node of a
context destroys its DDS participant, and Fast DDS can busy-wait there holding the GIL):

* **One rclpy context for the whole session** (fixture ``context``), kept alive by a node that
  lives as long as the session, so tests create and destroy nodes but never participants. A
  test that needs a process of its own starts it as a subprocess with a hard wall-clock kill.
* **A watchdog that needs no GIL**: every test runs under
  ``faulthandler.dump_traceback_later(limit, exit=True)``, whose thread is C-level. A test that
  hangs anywhere, even in C code holding the GIL, ends the session within ``limit`` seconds
  with every thread's Python stack on stderr and exit code 1, instead of hanging CI.
  ``limit`` is ``DUAXEL_TEST_WATCHDOG_S`` (default :data:`WATCHDOG_DEFAULT_S`), generous for
  the slowest test. pytest-timeout (setup.cfg) stays as the gentler first line: it fails a
  stuck test and goes on when the GIL is free.
"""

import atexit
import fcntl
import faulthandler
import gc
import os
from pathlib import Path
import subprocess
import sys

# Set before any test imports rclpy: the middleware reads these at rclpy.init().
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))


def _parallel_worker_domain(base, worker, count):
    """The ROS domain of parallel test worker ``worker`` of ``count`` (pytest-xdist's ``-n``).

    The workers' closed loops use the same topic names, so each takes a domain of its own, far
    enough from the others' that the job pools a test starts (domain + 1, + 2, ...) stay apart;
    ids wrap within 1..101 as :func:`duaxel_control.sim.domains.worker_domains` does.

    >>> [_parallel_worker_domain(10, k, 2) for k in range(2)]
    [10, 60]
    """
    return (base - 1 + worker * (101 // max(count, 1))) % 101 + 1


if os.environ.get('PYTEST_XDIST_WORKER', '').startswith('gw'):
    os.environ['ROS_DOMAIN_ID'] = str(_parallel_worker_domain(
        int(os.environ['ROS_DOMAIN_ID']), int(os.environ['PYTEST_XDIST_WORKER'][2:]),
        int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))))

import pytest  # noqa: E402  (after the environment, which must come first)

#: Wall seconds one test (setup, call and teardown) may take before the watchdog ends the run.
WATCHDOG_DEFAULT_S = 240.0
#: Wall seconds the session's own ROS teardown may take.
SESSION_TEARDOWN_S = 60.0
#: Imports every module with compiled kernels (they compile, or load from the cache, on import).
WARM_KERNELS = 'import duaxel_control.controller_runtime'
#: Wall seconds the colcon build of the install space may take (within one test's watchdog).
BUILD_TIMEOUT_S = 180.0
ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'duaxel_control'


class _RealStderr:
    """The terminal's stderr, for the watchdog's dump (pytest's fd capture swaps out fd 2)."""

    file = sys.__stderr__


def pytest_configure(config):
    """Keep a duplicate of the real fd 2 while pytest's capture is suspended (it is now)."""
    _RealStderr.file = os.fdopen(os.dup(sys.__stderr__.fileno()), 'w')


def _arm_watchdog(seconds):
    """Dump every thread's stack to the real stderr and exit 1 after ``seconds`` (C thread)."""
    faulthandler.dump_traceback_later(seconds, exit=True, file=_RealStderr.file)


def watchdog_limit():
    """The per-test watchdog limit in seconds (``DUAXEL_TEST_WATCHDOG_S``; 0 turns it off)."""
    text = os.environ.get('DUAXEL_TEST_WATCHDOG_S', '')
    try:
        return float(text) if text else WATCHDOG_DEFAULT_S
    except ValueError:
        raise pytest.UsageError(f'DUAXEL_TEST_WATCHDOG_S must be a number of seconds, '
                                f'got {text!r}') from None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Run each test (setup, call, teardown) under the watchdog; cancel it afterwards."""
    limit = watchdog_limit()
    if limit > 0:
        # The test is named by its frames in the dump.
        _arm_watchdog(limit)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope='session')
def context():
    """The session's rclpy context, with a long-lived node holding its DDS participant.

    Tests create and destroy their own nodes on it; nobody but this fixture shuts it down.
    Its teardown (the session's only participant destruction) runs under the watchdog too.
    """
    import rclpy  # here, so the core library's tests also run where rclpy is not installed

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    keeper = rclpy.create_node('test_session_keeper', context=ctx, enable_rosout=False,
                               start_parameter_services=False)
    yield ctx
    _arm_watchdog(SESSION_TEARDOWN_S)
    try:
        gc.collect()  # nodes a test dropped without destroying go now, while keeper lives
        keeper.destroy_node()
        rclpy.try_shutdown(context=ctx)
    finally:
        faulthandler.cancel_dump_traceback_later()


@pytest.fixture
def closed_loop_on_shared_context(context, monkeypatch):
    """Make the experiment's :class:`ClosedLoop` runs use the session context (no participant).

    For tests that drive ``duaxel_control.sim.run.run_scenario`` (directly, or through the
    experiment's ``main``), which builds its loops itself: use with ``pytest.mark.usefixtures``.
    """
    import functools

    from duaxel_control.sim import run
    from duaxel_control.sim.closed_loop import ClosedLoop

    monkeypatch.setattr(run, 'ClosedLoop', functools.partial(ClosedLoop, context=context))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Guard the interpreter's exit as well (it frees whatever nodes are left).

    A parallel worker (pytest-xdist) that has run its share waits, unconfigured, until the
    whole run ends: its guard starts when its interpreter exits.
    """
    if watchdog_limit() > 0:
        if hasattr(config, 'workerinput'):
            atexit.register(_arm_watchdog, SESSION_TEARDOWN_S)
        else:
            _arm_watchdog(SESSION_TEARDOWN_S)


@pytest.fixture(scope='session')
def install_prefix(tmp_path_factory):
    """colcon-built install space of the package (once per run); its install prefix.

    Parallel test workers share one build (the first to take the lock builds it, the others
    wait for it). What colcon printed is kept beside it, in ``colcon_output.txt``.
    """
    root = tmp_path_factory.getbasetemp()
    if root.name.startswith('popen-gw'):
        root = root.parent  # a parallel worker's: the run's directory is above every worker's
    base = root / 'colcon'
    done_marker = base / 'colcon_output.txt'
    with open(root / 'colcon.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done_marker.exists():
            command = [sys.executable, '-m', 'colcon', '--log-base', str(base / 'log'), 'build',
                       '--base-paths', str(ROOT), '--build-base', str(base / 'build'),
                       '--install-base', str(base / 'install')]
            base.mkdir(exist_ok=True)
            done = subprocess.run(command, check=False, capture_output=True, text=True,
                                  timeout=BUILD_TIMEOUT_S, cwd=base)
            assert done.returncode == 0, done.stdout + done.stderr
            # Compile the installed copy's kernels once, before the nodes started from it
            # would each compile them (numba caches them beside the installed sources).
            site = next((base / 'install' / PACKAGE / 'lib').glob('python3*/site-packages'))
            warm = subprocess.run([sys.executable, '-c', WARM_KERNELS], check=False,
                                  capture_output=True, text=True, timeout=BUILD_TIMEOUT_S,
                                  env=dict(os.environ, PYTHONPATH=str(site)))
            assert warm.returncode == 0, warm.stdout + warm.stderr
            done_marker.write_text(done.stdout + done.stderr, encoding='utf-8')
    return base / 'install' / PACKAGE


@pytest.fixture
def installed_env(install_prefix, monkeypatch):
    """os.environ as after ``source install/setup.bash`` (ROS_* variables inherited)."""
    site = next((install_prefix / 'lib').glob('python3*/site-packages'))
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join(
        [str(install_prefix)] + [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(
            os.pathsep) if p]))
    # Only the install space, not the source tree: the installed package must stand alone.
    monkeypatch.setenv('PYTHONPATH', str(site))
    return dict(os.environ)
