"""pybullet, imported once for the simulator with its start-up banner kept off stderr.

``from duaxel_control.sim.bullet import p`` is the pybullet module (``world.py`` and ``plant.py``
use it); importing pybullet directly elsewhere still works, it only prints the banner first.
"""

import ctypes
import importlib
import os
import sys


def import_without_banner(name):
    """Import the C extension ``name`` with whatever its initialisation prints kept quiet.

    pybullet's module initialisation prints ``pybullet build time: ...`` on stderr (C
    ``printf``), which would open every simulator start and experiment with a line that looks
    like a problem: file descriptor 2 points at ``/dev/null`` for the import only (Python's
    ``sys.stderr`` and the C streams flushed first, so nothing of ours is lost). An import that
    fails still raises.
    """
    if name in sys.modules:
        return sys.modules[name]
    libc = ctypes.CDLL(None)
    sys.stderr.flush()
    libc.fflush(None)
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        module = importlib.import_module(name)
        libc.fflush(None)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return module


#: The pybullet module.
p = import_without_banner('pybullet')
