"""ROS domain ids for closed loops run side by side.

Every closed loop uses the same topic names, so loops that run at the same time (the
experiment's ``--jobs``, a campaign's workers, the test suite's parallel workers) must each be
alone in a ROS domain.
"""

import os


def worker_domains(count, base=None):
    """``count`` ROS domain ids after the caller's ``ROS_DOMAIN_ID``: base + 1, + 2, ...

    Ids wrap within 1..101, the range ROS 2 documents as safe on Linux.

    >>> worker_domains(3, base=30), worker_domains(2, base=100)
    ([31, 32, 33], [101, 1])
    """
    base = int(os.environ.get('ROS_DOMAIN_ID', '0')) if base is None else int(base)
    return [(base + k) % 101 + 1 for k in range(count)]
