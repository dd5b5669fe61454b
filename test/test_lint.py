"""Style gate, as ament_flake8 / ament_pep257 are in a ros2 pkg create package (via ruff)."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_ruff_finds_no_style_or_docstring_problems():
    result = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--no-cache',
                             '--output-format', 'concise', str(ROOT)],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr


def _lint_imports(package_root):
    """Run ``lint-imports`` on the contracts in ``.importlinter`` against ``package_root``."""
    lint = Path(sys.executable).with_name('lint-imports')
    return subprocess.run([str(lint), '--config', str(ROOT / '.importlinter'), '--no-cache'],
                          capture_output=True, text=True, cwd=package_root,
                          env={**os.environ, 'PYTHONPATH': str(package_root)})


def test_import_layers_hold():
    result = _lint_imports(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize('module, forbidden', [
    ('kinematics', 'rclpy'),                 # the core without ROS
    ('rotations', 'duaxel_control.sim'),     # the rover side without the simulator
    ('sim/sensor_model', 'pybullet'),        # the simulator's models without pybullet
    ('sim/faults', 'duaxel_control.sim.plant'),  # the simulator's layers
])
def test_import_linter_fails_when_a_module_imports_what_its_contract_forbids(tmp_path, module,
                                                                             forbidden):
    # The contracts must be able to fail: the same package with one forbidden import.
    copy = tmp_path / 'duaxel_control'
    shutil.copytree(ROOT / 'duaxel_control', copy,
                    ignore=shutil.ignore_patterns('__pycache__'))
    source = copy / f'{module}.py'
    source.write_text(source.read_text() + f'\nimport {forbidden}  # noqa\n')
    result = _lint_imports(tmp_path)
    assert result.returncode != 0
    name = 'duaxel_control.' + module.replace('/', '.')
    assert f'{name} is not allowed to import {forbidden}' in result.stdout, result.stdout
