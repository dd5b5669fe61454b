"""The goals of roll compensation with the realistic default sensors (VN-100-class IMU).

Closed-loop runs of the nodes' runtimes on the pybullet plant in lockstep, deterministic for a
seed: the figures on the library loop (:class:`~duaxel_control.sim.library_loop.LibraryLoop`, the
same figures to the bit as ``duaxel_sim`` and ``duaxel_controller`` over ROS topics,
``test_library_loop.py``, at a quarter of the cost); the tight turn over ROS. Each goal is checked
at the worst of seeds 0-4 (picked once by running the experiment over those seeds; the figures are
in the comments) plus one more seed.
"""

import math
from pathlib import Path
import tempfile

import numpy as np
import pytest
import yaml

from duaxel_control.resources import share_path
from duaxel_control.sim.library_loop import LibraryLoop
from duaxel_control.sim.run import run_scenario
from duaxel_control.sim.metrics import summarise

pytestmark = [pytest.mark.sim, pytest.mark.usefixtures('closed_loop_on_shared_context')]

_FOLDER = Path(tempfile.mkdtemp(prefix='duaxel_goal_scenarios_'))
_RUNS = {}


def scenario(name, variant='', sensors=None, drive=None, controller=...):
    """A shipped scenario, optionally with sensor overrides, another drive or controller."""
    path = _FOLDER / f'{name}{variant}.yaml'
    if not path.exists():
        data = yaml.safe_load(share_path('config', 'scenarios', f'{name}.yaml').read_text())
        if sensors is not None:
            data['sensors'] = sensors
        if drive is not None:
            data['drive'] = drive
        if controller is None:
            data.pop('controller', None)
        elif controller is not ...:
            data['controller'] = controller
        path.write_text(yaml.safe_dump(data))
    return path


def figures(path, mode, seed):
    """``summarise`` of one run on the library loop, cached for the module."""
    key = (str(path), mode, seed)
    if key not in _RUNS:
        _RUNS[key] = summarise(run_scenario(path, mode, seed=seed, loop=LibraryLoop))
    return _RUNS[key]


# ramp_right, seeds 0-4 (ON, tilt from gyro + accelerometer): final heading
# 0.001/0.004/0.003/0.001/0.001 deg (mean 0.002), final lateral 0.031/0.015/0.009/0.019/0.002 cm
# (mean 0.015); OFF 0.610 deg / 6.43 cm on every seed. Seed 1 has the worst heading, seed 0 the
# worst lateral offset.
@pytest.mark.parametrize('seed', [1, 0])
def test_ramp_right_on_is_far_better_than_off_at_the_worst_seed(seed):
    on = figures(scenario('ramp_right'), 'on', seed)
    off = figures(scenario('ramp_right'), 'off', seed)
    assert on['settled_on_flat_ground'] and off['settled_on_flat_ground']
    assert on['final_heading_error_deg'] <= 0.05
    assert on['final_lateral_offset_cm'] <= 1.0
    assert 10 * on['final_lateral_offset_cm'] <= off['final_lateral_offset_cm']
    assert 10 * on['final_heading_error_deg'] <= off['final_heading_error_deg']


# flat, seeds 0-4: ON final heading 0.001 deg and lateral 0.086-0.087 cm on every seed, OFF
# 0.001 deg / 0.086 cm: seed 0 differs most (0.001 cm).
@pytest.mark.parametrize('seed', [0, 1])
def test_flat_on_matches_off(seed):
    on = figures(scenario('flat'), 'on', seed)
    off = figures(scenario('flat'), 'off', seed)
    assert abs(on['final_heading_error_deg'] - off['final_heading_error_deg']) <= 0.02
    assert abs(on['final_lateral_offset_cm'] - off['final_lateral_offset_cm']) <= 0.5


# ramp_right with imu_orientation_noise 0.005 rad (about 6x the VN-100's), seeds 0-4, ON final
# heading / lateral: with the default fused tilt (the orientation is not used) as on the plain
# ramp, 0.001/0.004/0.003/0.001/0.001 deg and 0.031/0.015/0.009/0.019/0.002 cm; with
# tilt_source orientation 0.046/0.005/0.039/0.059/0.009 deg and 0.35/0.09/0.29/0.44/0.12 cm
# (worst: seed 3); OFF 0.610 deg / 6.43 cm on every seed.
@pytest.mark.parametrize('tilt_source, seed', [('fused', 1), ('orientation', 3)])
def test_ramp_right_with_a_noisy_imu_on_still_beats_off(tilt_source, seed):
    path = scenario('ramp_right', f'_noisy_imu_{tilt_source}',
                    sensors={'imu_orientation_noise': 0.005},
                    controller={'kp': 0.1, 'tilt_source': tilt_source})
    on, off = figures(path, 'on', seed), figures(path, 'off', seed)
    assert on['final_heading_error_deg'] < off['final_heading_error_deg']
    assert on['final_lateral_offset_cm'] < off['final_lateral_offset_cm']


# ramp_right with a 10x noisier accelerometer (0.069 m/s^2 per sample) and a 10x larger gyro bias
# (4.8e-4 rad/s, 100 deg/h), seeds 0-4, ON final heading 0.009/0.008/0.000/0.018/0.018 deg and
# lateral 0.13/0.08/0.01/0.20/0.04 cm; OFF 0.610 deg / 6.43 cm. Seeds 3 and 4 have the worst
# heading, seed 3 the worst lateral offset.
@pytest.mark.parametrize('seed', [4, 3])
def test_ramp_right_with_a_worse_accelerometer_and_gyro_still_meets_the_goals(seed):
    path = scenario('ramp_right', '_worse_imu', sensors={
        'imu_linear_acceleration_noise': 0.069, 'gyro_bias': 4.8e-4})
    on, off = figures(path, 'on', seed), figures(path, 'off', seed)
    assert on['final_heading_error_deg'] <= 0.05
    assert on['final_lateral_offset_cm'] <= 1.0
    assert 10 * on['final_heading_error_deg'] <= off['final_heading_error_deg']
    assert 10 * on['final_lateral_offset_cm'] <= off['final_lateral_offset_cm']


def _circle_radius(x, y):
    """Radius of the least-squares circle through the points (x, y), m (Kasa fit)."""
    design = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    cx, cy, c = np.linalg.lstsq(design, x * x + y * y, rcond=None)[0]
    return math.sqrt(c + cx * cx + cy * cy)


# teleop_twist_keyboard's default twist (0.5 m/s, 1.0 rad/s) on flat ground for 15 s with the
# shipped controller defaults (kp 1.0), seeds 0 and 1: radius 0.6006 m (+0.02 %) over the last
# 7 s, max |steer| 0.785 rad (the max_steer_angle clip, 0.215 rad from the 1.0 rad stops). With
# the paper's kp 0.1 the Axels take 5 s to settle and the circle is 0.707 m (+18 %).
@pytest.mark.parametrize('seed', [0, 1])
def test_tight_turn_drives_the_tightest_passive_circle_clear_of_the_stops(seed):
    path = scenario('flat', '_tight_turn', drive={'linear': 0.5, 'angular': 1.0,
                                                  'duration': 15.0}, controller=None)
    record = run_scenario(path, 'on', seed=seed)
    t, x, y = (np.asarray(record[k]) for k in ('t', 'x', 'y'))
    last = t >= t[-1] - 7.0
    passive_limit = 1.2 / (2 * math.tan(0.785))      # L / (2 tan max_steer_angle) = 0.6005 m
    assert abs(_circle_radius(x[last], y[last]) / passive_limit - 1) <= 0.05
    steer = np.abs(np.concatenate([record['steer_rear'], record['steer_front']]))
    assert steer.max() <= 1.0 - 0.05
