"""Status levels and the text of diagnostics: short messages, one value per reason, logging.

``diagnostic_msgs/DiagnosticStatus`` carries a level, a message and string values; ``ros2
topic echo`` cuts a string at 128 characters. The helpers here keep every text within that, put
each reason of a status into values of its own, and decide which status changes reach the log.
No ROS.
"""

from dataclasses import fields, is_dataclass
import math
import re

from duaxel_control.interface import WHEELS

#: Status levels, equal to ``diagnostic_msgs/DiagnosticStatus`` OK, WARN, ERROR.
OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}
#: Longest text of one diagnostic message or value (``ros2 topic echo`` cuts at 128).
MAX_TEXT = 128
_NUMBER = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|nan|inf')


def short(text, limit=MAX_TEXT):
    """``text`` cut to ``limit`` characters with an ellipsis.

    >>> short('x' * 200)[-4:], len(short('x' * 200))
    ('xxx…', 128)
    """
    return text if len(text) <= limit else text[:limit - 1] + '…'


class StatusLog:
    """Decides which status changes reach the log: level or wording changes, throttled.

    A status is logged when its level or its wording (numbers aside) changes; an OK after an
    OK is not; one wording that flaps is logged at most once per ``min_interval`` wall
    seconds. :meth:`update` returns ``(level, text)`` to log, or None.

    >>> log = StatusLog()
    >>> log.update(ERROR, 'no imu for 0.6 s', 0.0), log.update(ERROR, 'no imu for 0.7 s', 0.1)
    ((2, 'no imu for 0.6 s'), None)
    >>> log.update(OK, 'running', 0.2)
    (0, 'recovered: running')
    """

    def __init__(self, min_interval=1.0, memory=100):
        self.min_interval = min_interval
        self.memory = memory
        self._logged = None                 # (level, message without numbers) last logged
        self._logged_at = {}                # that signature -> wall time it was last logged

    def update(self, level, message, wall_s):
        """The log line for a new status at wall time ``wall_s`` (s), or None."""
        signature = (level, _NUMBER.sub('#', message))
        if signature == self._logged:
            return None
        previous, self._logged = self._logged, signature
        if level == OK and (previous is None or previous[0] == OK):
            return None
        if wall_s - self._logged_at.get(signature, -math.inf) < self.min_interval:
            return None
        if len(self._logged_at) > self.memory:          # bounded memory
            self._logged_at.clear()
        self._logged_at[signature] = wall_s
        return level, (f'recovered: {message}' if level == OK else message)


def _field_items(result):
    if hasattr(result, '_asdict'):
        return result._asdict().items()
    if is_dataclass(result):
        return ((f.name, getattr(result, f.name)) for f in fields(result))
    raise TypeError(f'not a NamedTuple or dataclass: {type(result).__name__}')


#: Element names of a per-Axel pair and of a per-wheel quadruple in the diagnostics.
_ELEMENT_NAMES = {2: ('rear', 'front'), 4: WHEELS}


def result_values(result, skip=('wheel_speeds',)):
    """``{key: value}`` of every field of a step result, sequences split per Axel / wheel.

    The diagnostics follow the library's ``StepResult`` as it grows, with no second list.

    >>> from typing import NamedTuple
    >>> class R(NamedTuple):
    ...     steer_target: tuple
    ...     converged: bool
    >>> result_values(R((0.1, 0.2), True))
    {'steer_target_rear': 0.1, 'steer_target_front': 0.2, 'converged': True}
    """
    pairs = {}
    for name, value in _field_items(result):
        if name in skip:
            continue
        if isinstance(value, (tuple, list)) or getattr(value, 'ndim', 0) == 1:
            value = list(value)
            labels = _ELEMENT_NAMES.get(len(value), tuple(range(len(value))))
            pairs.update({f'{name}_{label}': v for label, v in zip(labels, value)})
        else:
            pairs[name] = value
    return pairs


def shown(value):
    """A diagnostic value as text: bools lower case, floats to 6 digits, at most 128 chars.

    >>> shown(True), shown(0.123456789), shown([1.0, 2.0])
    ('true', '0.123457', '[1.0, 2.0]')
    """
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f'{value:.6g}'
    if hasattr(value, 'item') and getattr(value, 'ndim', 1) == 0:
        return shown(value.item())
    return short(str(value))


def summary(message, limit=MAX_TEXT):
    """``(short message, [reasons])``: the first reason (cut) and how many more, all reasons.

    A status joins its reasons with ``'; '``; the diagnostic message shows the first one and
    the count, each reason goes to its own value.

    >>> summary('a; b; c')
    ('a; b; c', ['a', 'b', 'c'])
    >>> summary('a' * 100 + '; ' + 'b' * 100)[0][-12:]
    'aa (+1 more)'
    """
    reasons = message.split('; ')
    if len(message) <= limit:
        return message, reasons
    more = f' (+{len(reasons) - 1} more)' if len(reasons) > 1 else ''
    return short(reasons[0], limit - len(more)) + more, reasons


def reason_values(reasons, limit=MAX_TEXT):
    """``{key: text}``: reason ``k`` as ``reason_k``, continued in ``reason_k_2``, ... (<= limit).

    >>> reason_values(['ab', 'cdefg'], limit=3)
    {'reason_1': 'ab', 'reason_2': 'cde', 'reason_2_2': 'fg'}
    """
    values = {}
    for k, reason in enumerate(reasons, 1):
        for part, start in enumerate(range(0, max(len(reason), 1), limit), 1):
            values[f'reason_{k}' + (f'_{part}' if part > 1 else '')] = \
                reason[start:start + limit]
    return values


