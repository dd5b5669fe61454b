r"""ROS 2 parameter files read as rcl reads them: which sections apply to a node; no ROS.

A parameters file maps node names to ``{ros__parameters: {...}}`` sections. A section applies
to a node when its key, made absolute (``duaxel_controller`` is ``/duaxel_controller``), matches
the node's fully qualified name with ``/*`` standing for one namespace level or name and
``/**`` for any number of levels (rclpy's ``_populate_node_parameters_from_rcl_params``:
``/*`` becomes the regular expression ``(/\w+)`` and the whole key must match). So

- ``/**`` applies to every node,
- ``/**/duaxel_controller`` to a node named ``duaxel_controller`` in any namespace (the
  shipped files' key),
- ``duaxel_controller`` or ``/duaxel_controller`` only to that node in the root namespace: a
  rover started with ``-r __ns:=/rover2`` does not read it.

Every applying section is used, in the file's order, later ones winning.
:func:`params_files` finds the ``--params-file`` arguments of a command line as rcl parses them
(within ``--ros-args ... [--]``), so a node can say when a file it was given has no section for
it (:func:`unmatched_sections`).

>>> section_applies('/**/duaxel_controller', '/rover2/duaxel_controller')
True
>>> section_applies('duaxel_controller', '/rover2/duaxel_controller')
False
"""

import re

#: rcl's ROS-argument options that take a value (rcl_arguments.c), besides ``--params-file``.
_VALUED_OPTIONS = ('-p', '--param', '-r', '--remap', '-e', '--enclave', '--log-level',
                   '--log-config-file', '--log-file-name')


def section_applies(key, fully_qualified_name):
    """Whether the section ``key`` of a parameters file applies to the node of that name.

    >>> [section_applies(k, '/duaxel_sim') for k in ('/**', 'duaxel_sim', '/*', '/*/duaxel_sim')]
    [True, True, True, False]
    """
    key = str(key)
    if not key:
        return False
    absolute = key if key.startswith('/') else '/' + key
    pattern = re.escape(absolute).replace(re.escape('/*'), r'(/\w+)').replace(r'\*', '*')
    return re.fullmatch(pattern, fully_qualified_name) is not None


def fully_qualified_name(node_name, namespace='/'):
    """``/ns/name`` of a node (``namespace`` absolute, ``/`` for the root).

    >>> fully_qualified_name('duaxel_controller'), fully_qualified_name('c', '/rover2')
    ('/duaxel_controller', '/rover2/c')
    """
    return namespace.rstrip('/') + '/' + node_name


def flatten_parameters(tree, prefix=''):
    """YAML nesting to ROS names: ``{'linear': {'x': {'a': 1}}}`` -> ``{'linear.x.a': 1}``.

    >>> flatten_parameters({'kp': 0.1, 'linear': {'x': {'max_velocity': 1.0}}})
    {'kp': 0.1, 'linear.x.max_velocity': 1.0}
    """
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten_parameters(value, name + '.'))
        else:
            flat[name] = value
    return flat


def read_document(path):
    """The mapping of a parameters file; ``ValueError`` naming the file if it is not one."""
    import yaml  # here: the nodes get their files through rcl, not through this module

    with open(path, encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    if not isinstance(document, dict):
        raise ValueError(f'{path}: not a ROS 2 parameters file (a mapping of node names)')
    return document


def node_parameters(path, node_name, namespace='/'):
    """The parameters a ROS 2 parameters file sets for a node, ``{ROS name: value}``.

    ``node_name`` in ``namespace``: every section that applies to it
    (:func:`section_applies`), in the file's order, later ones winning. Raises ``ValueError``
    naming the file when no section applies or the layout is not that of a parameters file.
    """
    document = read_document(path)
    name = fully_qualified_name(node_name, namespace)
    values, found = {}, False
    for key, section in document.items():
        if not section_applies(key, name):
            continue
        found = True
        try:
            values.update(flatten_parameters(section['ros__parameters']))
        except (KeyError, TypeError, AttributeError) as error:
            raise ValueError(f'{path}: expected {key}: ros__parameters: a mapping') from error
    if not found:
        raise ValueError(f'{path}: no section for {name} (expected /**/{node_name}: or '
                         f'{name}:, found {", ".join(map(str, document)) or "none"})')
    return values


def params_files(args):
    """The ``--params-file`` values of a command line, in order, as rcl parses its ROS args.

    ROS arguments sit between ``--ros-args`` and ``--`` (or the end), and there may be several
    such groups; an option's value is never taken for an option.

    >>> params_files(['node', '--params-file', 'x.yaml', '--ros-args', '-p', 'a:=1',
    ...               '--params-file', 'a.yaml', '--', '--ros-args', '--params-file', 'b.yaml'])
    ['a.yaml', 'b.yaml']
    """
    files, inside, words = [], False, iter(args or ())
    for word in words:
        if not inside:
            inside = word == '--ros-args'
        elif word == '--':
            inside = False
        elif word == '--params-file':
            value = next(words, None)
            if value is not None:
                files.append(value)
        elif word in _VALUED_OPTIONS:
            next(words, None)
    return files


def unmatched_sections(path, name):
    """The section keys of the file at ``path`` when none applies to node ``name``, else None.

    ``name`` is the node's fully qualified name. A file rcl could not have read either is left
    to rcl (None).
    """
    try:
        document = read_document(path)
    except (OSError, ValueError):
        return None
    keys = [str(key) for key in document]
    return None if any(section_applies(key, name) for key in keys) else keys
