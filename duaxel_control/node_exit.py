"""A bounded exit for the nodes' entry points: teardown under a hard-exit watchdog, ``--help``.

Destroying a node's DDS participant can stall (Fast DDS busy-waits for an in-flight discovery
callback, and rclpy makes that call holding the GIL). A node asked to stop must still be gone
within 2 s, its final command already sent, so ``main()`` runs its teardown inside
:class:`TeardownWatchdog`: after ``budget_s`` a Python timer logs ``teardown overran, exiting
hard`` and ends the process with ``os._exit``; should the GIL be held (the timer cannot run
then), the C-level thread of ``faulthandler.dump_traceback_later`` ends it ``grace_s`` later,
printing ``Timeout (...)!`` and every thread's stack. Either way the exit code is
:data:`HARD_EXIT_CODE`.

Test hook: the environment variable ``DUAXEL_TEST_STALL_TEARDOWN`` makes
:func:`stall_if_requested` (called by the nodes just before they destroy themselves) stall the
teardown: ``gil`` blocks in C holding the GIL (libc ``sleep`` through ``ctypes.PyDLL``),
``sleep`` blocks releasing it (``time.sleep``). Only the tests set it.

No ROS imports: this is process plumbing.
"""

import ctypes
import faulthandler
import os
import sys
import threading
import time

#: What the Python-level watchdog logs (``<node>: teardown overran, exiting hard``).
HARD_EXIT_MESSAGE = 'teardown overran, exiting hard'
#: Exit code of a hard exit (the C-level ``faulthandler`` path always exits 1).
HARD_EXIT_CODE = 1
#: Wall seconds from the stop request to the Python-level hard exit.
TEARDOWN_BUDGET_S = 1.4
#: Further wall seconds before the C-level hard exit (when the GIL is held).
TEARDOWN_GRACE_S = 0.3
#: The test hook's environment variable (see the module docstring).
STALL_TEARDOWN_ENV = 'DUAXEL_TEST_STALL_TEARDOWN'
STALL_SECONDS = 30


class TeardownWatchdog:
    """Ends the process if the code inside ``with`` overruns ``budget_s`` wall seconds.

    Args:
        name: the node's name, prefixed to the log line.
        budget_s: wall seconds before the Python-level hard exit.
        grace_s: further seconds before the C-level one (``faulthandler``, needs no GIL).

    ``faulthandler``'s later-dump is process-wide: arming replaces, disarming cancels, any
    other one (made for a process's entry point, not for library use).
    """

    def __init__(self, name, budget_s=TEARDOWN_BUDGET_S, grace_s=TEARDOWN_GRACE_S):
        self.name = name
        self.budget_s = float(budget_s)
        self.grace_s = float(grace_s)
        self.deadline = None
        self._timer = None

    def remaining(self):
        """Wall seconds left of the budget (the full budget before :meth:`arm`)."""
        if self.deadline is None:
            return self.budget_s
        return max(0.0, self.deadline - time.monotonic())

    def arm(self):
        """Start both watchdogs (idempotent)."""
        if self._timer is not None:
            return
        self.deadline = time.monotonic() + self.budget_s
        faulthandler.dump_traceback_later(self.budget_s + self.grace_s, exit=True,
                                          file=sys.__stderr__)
        self._timer = threading.Timer(self.budget_s, self._exit_hard)
        self._timer.daemon = True
        self._timer.start()

    def disarm(self):
        """Stop both watchdogs: the teardown finished in time."""
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
            faulthandler.cancel_dump_traceback_later()

    def _exit_hard(self):
        try:
            sys.__stderr__.write(f'{self.name}: {HARD_EXIT_MESSAGE} '
                                 f'(more than {self.budget_s:g} s)\n')
            sys.__stderr__.flush()
        finally:
            os._exit(HARD_EXIT_CODE)

    def __enter__(self):
        """Arm on entry."""
        self.arm()
        return self

    def __exit__(self, *exc):
        """Disarm on exit."""
        self.disarm()


def stall_if_requested():
    """The test hook: stall here if ``DUAXEL_TEST_STALL_TEARDOWN`` asks for it."""
    mode = os.environ.get(STALL_TEARDOWN_ENV, '')
    if mode == 'gil':
        # ctypes.PyDLL keeps the GIL across the call (ctypes.CDLL would release it).
        ctypes.PyDLL(None).sleep(STALL_SECONDS)
    elif mode == 'sleep':
        time.sleep(STALL_SECONDS)
    elif mode:
        raise ValueError(f'{STALL_TEARDOWN_ENV} must be gil or sleep, got {mode!r}')


def wants_help(args):
    """Whether ``-h``/``--help`` is among the node's own arguments (those before ``--ros-args``).

    >>> wants_help(['duaxel_sim', '--help']), wants_help(['x', '--ros-args', '-p', 'a:=--help'])
    (True, False)
    """
    own = list(args[1:])
    if '--ros-args' in own:
        own = own[:own.index('--ros-args')]
    return any(arg in ('-h', '--help') for arg in own)


def node_usage(node_name, summary, topics, schema, examples=()):
    """The ``--help`` text of a node: usage, what it does, its topics, every parameter.

    ``topics`` are :class:`~duaxel_control.interface.Topic` rows, ``schema`` the node's
    :class:`~duaxel_control.parameter_schema.ParameterSchema`; ``examples`` are command lines.
    """
    import textwrap
    lines = [f'usage: ros2 run duaxel_control {node_name} [-h] [--ros-args --params-file FILE '
             '| -p NAME:=VALUE ...]', '']
    lines += textwrap.wrap(summary, 99)
    lines += ['', 'Topics (relative names follow a namespace or remapping):']
    for topic in topics:
        lines.append(f'  {topic.direction:<4} {topic.name}  {topic.type}')
        lines += textwrap.wrap(topic.about, 99, initial_indent=' ' * 7,
                               subsequent_indent=' ' * 7)
    lines += ['', 'Parameters (defaults in the shipped config/<node>.yaml):']
    lines += schema.help_lines()
    if examples:
        lines += ['', 'Examples:'] + [f'  {example}' for example in examples]
    lines += ['', 'SIGINT/SIGTERM: exit 0 within 2 s, even if the DDS teardown stalls.']
    return '\n'.join(lines) + '\n'
