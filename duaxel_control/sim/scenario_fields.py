"""The checks of a scenario file's values: each names the field as a dotted path.

Every section of a scenario (``scenario.py``, ``obstacles.py``, ``sensor_profiles.py``,
``faults.py``) reads its mapping with these, so a refusal always reads
``<dotted.field>: <what it must be>, got <value>``, e.g.
``obstacles[0].height: must be a positive number, got -0.1``.
"""

import math


class ScenarioError(ValueError):
    """A scenario file is missing, unreadable or malformed; the message names the field."""


#: The ``default`` of a key that is required.
MISSING = object()


def check_keys(data, where, allowed, required=(), *, error=ScenarioError, root='scenario'):
    """Refuse a non-mapping, a key not in ``allowed`` or a missing ``required`` key.

    ``error`` is the exception raised and ``root`` names the top level (``where`` empty): the
    campaign specs check their sections with the same wording (``SpecError``, ``spec``).
    """
    label = where or root
    if not isinstance(data, dict):
        raise error(f'{label}: must be a mapping, got {shown(data)}')
    unknown = sorted(str(k) for k in data if k not in allowed)
    if unknown:
        raise error(
            f"{label}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(allowed))})")
    for key in required:
        if key not in data:
            raise error(f'{dotted(where, key)}: required')


def dotted(where, key):
    """The dotted name of ``key`` in the section ``where`` (``obstacles[0].height``)."""
    return f'{where}.{key}' if where else str(key)


def shown(value):
    """``value`` as a refusal quotes it."""
    return repr(value) if not isinstance(value, str) else f"'{value}'"


def number(data, key, where, *, default=MISSING, positive=False, non_negative=False):
    """``data[key]`` as a finite float (``positive``: > 0, ``non_negative``: >= 0).

    A missing or null key gives ``default``, or is refused when there is none.
    """
    name = dotted(where, key)
    if key not in data or data[key] is None:
        if default is MISSING:
            raise ScenarioError(f'{name}: required')
        return default
    value = data[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if positive and not (ok and value > 0):
        raise ScenarioError(f'{name}: must be a positive number, got {shown(value)}')
    if non_negative and not (ok and value >= 0):
        raise ScenarioError(f'{name}: must be a non-negative number, got {shown(value)}')
    if not ok:
        raise ScenarioError(f'{name}: must be a finite number, got {shown(value)}')
    return float(value)


def choice(data, key, where, choices, *, default=MISSING):
    """``data[key]``, one of ``choices`` (``default`` when missing, refused without one)."""
    name = dotted(where, key)
    if key not in data:
        if default is MISSING:
            raise ScenarioError(f'{name}: required (one of: {", ".join(choices)})')
        return default
    value = data[key]
    if value not in choices:
        raise ScenarioError(f'{name}: must be one of {", ".join(choices)}, got {shown(value)}')
    return value


def vector3(data, key, where):
    """``[x, y, z]``, three finite numbers (zeros when the key is missing)."""
    if key not in data:
        return (0.0, 0.0, 0.0)
    value, name = data[key], dotted(where, key)
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ScenarioError(f'{name}: must be a list of 3 numbers [x, y, z], got {shown(value)}')
    return tuple(number({f'{name}[{i}]': v}, f'{name}[{i}]', '') for i, v in enumerate(value))
