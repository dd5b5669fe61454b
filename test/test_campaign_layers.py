"""The campaign tooling's import contracts (``.importlinter``) hold and can fail."""

import shutil

import pytest

from test_lint import _lint_imports, ROOT


@pytest.mark.parametrize('module, line, message', [
    ('campaign/executors.py', 'import ray', 'duaxel_control.campaign.executors is not allowed '
                                            'to import ray'),
    ('controller.py', 'import optuna', 'duaxel_control.controller is not allowed to import '
                                       'optuna'),
    ('controller_node.py', 'import pyarrow', 'duaxel_control.controller_node is not allowed to '
                                             'import pyarrow'),
])
def test_ray_optuna_and_pyarrow_stay_off_the_rover_and_ray_in_its_executor(tmp_path, module,
                                                                           line, message):
    copy = tmp_path / 'duaxel_control'
    shutil.copytree(ROOT / 'duaxel_control', copy, ignore=shutil.ignore_patterns('__pycache__'))
    path = copy / module
    path.write_text(path.read_text() + f'\n{line}  # noqa\n')
    result = _lint_imports(tmp_path)
    assert result.returncode != 0
    assert message in result.stdout
