"""A node's parameters as people read them: the docs table and the ``--help`` lines.

Both come from the :class:`~duaxel_control.parameter_schema.ParameterSpec` of each parameter
(its name, type, default, read-only flag and the :class:`~duaxel_control.settings.Setting`'s
range, unit and description), so the docs and ``--help`` say what the checks enforce.
"""

import textwrap

from duaxel_control.settings import shown


def markdown_table(specs):
    """A Markdown table of ``specs``: name, type, default, read-only, description."""
    rows = ['| name | type | default | read-only | description |',
            '|---|---|---|---|---|']
    for spec in specs:
        default = spec.default
        shown = ('[' + ', '.join(str(v) for v in default) + ']' if isinstance(default, list)
                 else str(default).lower() if isinstance(default, bool) else repr(default)
                 if isinstance(default, str) else f'{default:g}')
        rows.append(f"| `{spec.name}` | {spec.type_name} | `{shown}` | "
                    f"{'yes' if spec.read_only else 'no'} | {spec.description} |")
    return '\n'.join(rows)


def _bounds_text(described):
    """``[0, 10] (m/s)/rad``, ``one of 'a', 'b'`` or ``''`` for a setting."""
    if described.choices:
        return 'one of ' + ', '.join(repr(c) for c in described.choices)
    if described.low is None and described.high is None:
        return described.unit
    low = '-inf' if described.low is None else shown(described.low)
    high = 'inf' if described.high is None else shown(described.high)
    text = (f"{'(' if described.low_open or described.low is None else '['}{low}, {high}"
            f"{')' if described.high_open or described.high is None else ']'}")
    return f'{text} {described.unit}'.rstrip()


def help_lines(specs, width=99):
    """``--help`` lines of ``specs``: name, type, default, read-only, then the description."""
    lines = []
    for spec in specs:
        flags = ', read-only' if spec.read_only else ''
        bounds = _bounds_text(spec.setting)
        lines.append(f'  {spec.name} ({spec.type_name}, default {spec.default!r}'
                     f"{', ' + bounds if bounds else ''}{flags})")
        lines += textwrap.wrap(spec.description, width, initial_indent=' ' * 6,
                               subsequent_indent=' ' * 6)
    return lines
