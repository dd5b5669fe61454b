"""The generated parts of the docs and ``--help`` agree with the code: topics and parameters."""

import importlib
import importlib.util
from pathlib import Path
import re

import pytest
from rclpy.parameter import Parameter

from duaxel_control.interface import CONTROLLER_TOPICS, FOLLOWER_TOPICS, SIM_TOPICS
from duaxel_control.ros_parameters import ROS_PARAMETERS

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location('generate_docs', ROOT / 'scripts' /
                                               'generate_docs.py')
generate_docs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(generate_docs)
#: Topics every rclpy node has, not the package's.
ROS_TOPICS = {'/rosout', '/parameter_events'}


@pytest.mark.parametrize('name', generate_docs.BLOCKS)
def test_every_generated_docs_block_is_up_to_date(name):
    path, text = generate_docs.BLOCKS[name]
    content = (ROOT / path).read_text(encoding='utf-8')
    match = generate_docs.block_pattern(name).search(content)
    assert match, f'{path}: no generated block {name!r}'
    assert text in match.group(0), (f'{path}: block {name!r} is stale: run scripts/run.sh '
                                    'python scripts/generate_docs.py')


def _node_topics(node):
    """``{(direction, resolved name, type)}`` the node created, rclpy's own topics aside."""
    found = set()
    for publisher in node.publishers:
        found.add(('out', publisher.topic_name, publisher.msg_type))
    for subscription in (*node.subscriptions, *getattr(node, 'polled_subscriptions', ())):
        found.add(('in', subscription.topic_name, subscription.msg_type))
    return {(direction, name, f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}")
            for direction, name, kind in found if name not in ROS_TOPICS}


def _help_parameters(text):
    """The parameter names a ``--help`` text lists (``  name (type, default ...``)."""
    return {match.group(1) for match in re.finditer(r'^  (\S+) \((?:bool|int|double|string)'
                                                     r'(?:\[\])?, default ', text, re.MULTILINE)}


def _accepted(node):
    """The parameters the node declares, rclpy's own aside."""
    return set(node._parameters) - set(ROS_PARAMETERS)


def _table(topics, node, skip=()):
    return {(t.direction, node.resolve_topic_name(t.name), t.type) for t in topics
            if t.name not in skip}


# (the node's module and class, its topics, topics it creates only on request, overrides)
HELP_CASES = {
    # /tf only with enable_odom_tf, which needs tf2_msgs (not in the PyPI wheels)
    'controller': ('duaxel_control.controller_node', 'DuAxelControllerNode', CONTROLLER_TOPICS,
                   ('/tf',), []),
    'follower': ('duaxel_control.path_follower_node', 'PathFollowerNode', FOLLOWER_TOPICS, (),
                 []),
    'sim': ('duaxel_control.sim.sim_node', 'DuAxelSimNode', SIM_TOPICS, (),
            [Parameter('lockstep', value=True)]),
}


@pytest.mark.parametrize('name', HELP_CASES)
def test_the_help_lists_exactly_the_nodes_topics_and_parameters(context, name):
    module_name, class_name, topics, skip, overrides = HELP_CASES[name]
    module = importlib.import_module(module_name)
    node = getattr(module, class_name)(context=context, start_parameter_services=False,
                                       parameter_overrides=overrides)
    try:
        assert _node_topics(node) == _table(topics, node, skip=skip)
        accepted = _accepted(node)
    finally:
        node.destroy_node()
    text = module.usage()
    assert _help_parameters(text) == accepted       # only parameters the node accepts
    for topic in topics:
        assert f'{topic.name}  {topic.type}' in text
    assert 'imu_noise_' not in text           # parameters of earlier versions, refused


def _strings_outside_docstrings(path):
    """``(line, text)`` of every string constant of a module that is not a docstring."""
    import ast
    tree = ast.parse(path.read_text(encoding='utf-8'))
    docstrings = set()
    for node in ast.walk(tree):
        body = getattr(node, 'body', None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and isinstance(
                body[0].value, ast.Constant):
            docstrings.add(id(body[0].value))
    return [(node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in docstrings]


def test_no_message_or_parameter_text_points_at_a_file_that_is_not_installed():
    # Logs, refusals, --help and `ros2 param describe` reach an installed package, which has
    # config/, urdf/ and the scenarios but no docs/ and no tests. (The campaign command line
    # runs from a source checkout, scripts/run.sh campaign, beside docs/.)
    found = []
    package = ROOT / 'duaxel_control'
    for path in sorted(p for p in package.rglob('*.py')
                       if p.relative_to(package).parts[0] != 'campaign'):
        for line, text in _strings_outside_docstrings(path):
            if re.search(r'docs/|README|\btest/|test_\w+\.py', text):
                found.append(f'{path.relative_to(ROOT)}:{line}: {text[:80]!r}')
    assert found == []
