"""Scenario faults: the section's parsing, the schedule, and what each event does to the rover.

The parsing and the sensor model's gyro faults run without pybullet; the pushes run on the
plant and the sensor dropouts through ``duaxel_sim`` and ``duaxel_controller`` in the closed
loop (marked ``sim``).
"""

import math

import numpy as np
import pytest
import yaml

from duaxel_control.sim.faults import (FaultSchedule, GyroBiasStep, GyroStuck, Push,
                                       SensorDropout)
from duaxel_control.sim.scenario import parse_scenario, ScenarioError
from duaxel_control.sim.sensor_profiles import Sensors
from duaxel_control.sim.sensor_model import SensorModel

SECTION = [
    {'kind': 'push', 'at': 1.0, 'for': 0.5, 'force': [0.0, 200.0, 0.0]},
    {'kind': 'sensor_dropout', 'at': 2.0, 'for': 1.0, 'topic': 'imu'},
    {'kind': 'gyro_stuck', 'at': 3.0, 'axis': 'x', 'value': 0.2},
    {'kind': 'gyro_bias_step', 'at': 4.0, 'axis': 'z', 'value': 1e-3},
]


def scenario_with(faults, **sections):
    return parse_scenario({'faults': faults, **sections})


# --- the section ----------------------------------------------------------------------------
def test_a_faults_section_is_parsed_into_its_events_in_order():
    push, dropout, stuck, step = scenario_with(SECTION).faults
    assert push == Push(at=1.0, duration=0.5, force=(0.0, 200.0, 0.0), torque=(0.0, 0.0, 0.0))
    assert dropout == SensorDropout(at=2.0, duration=1.0, topic='imu')
    assert stuck == GyroStuck(at=3.0, axis='x', value=0.2, duration=None)   # to the end
    assert step == GyroBiasStep(at=4.0, axis='z', value=1e-3)
    assert parse_scenario({}).faults == ()


@pytest.mark.parametrize('faults, message', [
    ({'kind': 'push'}, r'faults: must be a list of events'),
    ([{'at': 1.0}], r'faults\[0\]\.kind: required \(one of: push, sensor_dropout'),
    ([{'kind': 'earthquake', 'at': 1.0}], r"faults\[0\]\.kind: must be one of .* 'earthquake'"),
    ([SECTION[0], {'kind': 'push', 'force': [1, 0, 0]}], r'faults\[1\]\.at: required'),
    ([{'kind': 'push', 'at': -1.0, 'force': [1, 0, 0]}],
     r'faults\[0\]\.at: must be a non-negative number'),
    ([{'kind': 'push', 'at': 70.0, 'force': [1, 0, 0]}],
     r'faults\[0\]\.at: 70 s is not within the drive \(drive.duration 60 s\)'),
    ([{'kind': 'push', 'at': 1.0, 'for': 0.0, 'force': [1, 0, 0]}],
     r'faults\[0\]\.for: must be a positive number'),
    ([{'kind': 'push', 'at': 1.0}], r'faults\[0\]: a push needs force'),
    ([{'kind': 'push', 'at': 1.0, 'force': [1, 0]}],
     r'faults\[0\]\.force: must be a list of 3 numbers'),
    ([{'kind': 'push', 'at': 1.0, 'torque': [0, 'a', 0]}],
     r"faults\[0\]\.torque\[1\]: must be a finite number, got 'a'"),
    ([{'kind': 'push', 'at': 1.0, 'force': [1, 0, 0], 'where': 'front'}],
     r'faults\[0\]: unknown key\(s\) where \(allowed: at, for, force, kind, torque\)'),
    ([{'kind': 'sensor_dropout', 'at': 1.0, 'topic': 'cmd_vel'}],
     r"faults\[0\]\.topic: must be one of imu, joint_states, got 'cmd_vel'"),
    ([SECTION[0], SECTION[1], {'kind': 'gyro_stuck', 'at': 1.0, 'axis': 'w', 'value': 0.0}],
     r"faults\[2\]\.axis: must be one of x, y, z, got 'w'"),
    ([{'kind': 'gyro_stuck', 'at': 1.0, 'axis': 'x'}], r'faults\[0\]\.value: required'),
    ([{'kind': 'gyro_bias_step', 'at': 1.0, 'for': 2.0, 'axis': 'x', 'value': 0.1}],
     r'faults\[0\]: unknown key\(s\) for'),
    ([{'kind': 'gyro_bias_step', 'at': 1.0, 'axis': 'x', 'value': math.inf}],
     r'faults\[0\]\.value: must be a finite number'),
])
def test_a_bad_event_is_refused_naming_its_field(faults, message):
    with pytest.raises(ScenarioError, match=message):
        scenario_with(faults)


def test_the_schedule_says_which_events_act_when():
    schedule = FaultSchedule(scenario_with(SECTION).faults)
    assert schedule.active(0.5) == []
    assert [f.kind for f in schedule.active(1.2)] == ['push']
    assert [f.kind for f in schedule.active(2.5)] == ['sensor_dropout']
    assert [f.kind for f in schedule.active(1e4)] == ['gyro_stuck', 'gyro_bias_step']
    assert schedule.push(1.0) == ((0.0, 200.0, 0.0), (0.0, 0.0, 0.0))
    assert schedule.push(1.5) is None                            # the window is [at, at + for)
    assert schedule.dropped('imu', 2.0) and not schedule.dropped('joint_states', 2.0)
    assert not schedule.dropped('imu', 3.0)
    assert not FaultSchedule() and schedule


# --- the gyro faults in the sensor model ----------------------------------------------------
def gyro_record(faults, sensors, times, rate=(0.05, -0.02, 0.3)):
    """The gyro reading of a seeded sensor model at ``times`` (a turn at a constant rate)."""
    model = SensorModel(sensors, seed=3, faults=FaultSchedule(faults))
    q = np.array([0.0, 0.0, 0.0, 1.0])
    return np.array([model.imu(t, q, np.array(rate), np.array([0.0, 0.0, 9.81]))[1]
                     for t in times])


@pytest.mark.parametrize('profile', ['mems_vn100', 'ideal'])
def test_a_stuck_gyro_channel_reads_its_value_and_the_others_do_not(profile):
    sensors = Sensors.from_profile(profile)
    times = np.arange(0.0, 6.0, 0.02)
    stuck = GyroStuck(at=2.0, duration=2.0, axis='y', value=0.25)
    clean, faulty = gyro_record((), sensors, times), gyro_record((stuck,), sensors, times)
    window = (times >= 2.0) & (times < 4.0)
    assert np.all(faulty[window, 1] == 0.25)
    assert not np.any(clean[window, 1] == 0.25)
    # The other channels, and the stuck one outside its window, are the healthy readings.
    np.testing.assert_array_equal(faulty[:, [0, 2]], clean[:, [0, 2]])
    np.testing.assert_array_equal(faulty[~window], clean[~window])


def test_a_bias_step_shifts_its_channel_by_its_value_from_then_on():
    sensors = Sensors.from_profile('mems_vn100')
    times = np.arange(0.0, 6.0, 0.02)
    step = GyroBiasStep(at=3.0, axis='z', value=1e-3)
    clean, faulty = gyro_record((), sensors, times), gyro_record((step,), sensors, times)
    after = times >= 3.0
    np.testing.assert_allclose(faulty[after, 2] - clean[after, 2], 1e-3, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(faulty[~after], clean[~after])
    np.testing.assert_array_equal(faulty[:, :2], clean[:, :2])


# --- pushes on the plant --------------------------------------------------------------------
@pytest.mark.sim
@pytest.mark.parametrize('yaw', [0.0, math.pi / 2])
def test_a_push_moves_the_rover_along_the_world_force(yaw):
    # On loose ground (mu 0.5, 81 kg: about 400 N to slide) a 600 N shove for 0.3 s, along
    # world +x; yawed by 90 deg that is across the rover's wheels, whose motors hold them.
    from duaxel_control.sim.plant import DuAxelPlant

    def final_position(faults):
        scenario = parse_scenario({'start': {'yaw': yaw}, 'ground': {'friction': 0.5},
                                   'sensors': {'profile': 'ideal'}, 'faults': faults})
        with DuAxelPlant(scenario) as plant:
            plant.step(round(0.9 * plant.physics_rate))
            before_push = plant.base_pose().position
            plant.step(round(1.5 * plant.physics_rate))
            return before_push, plant.base_pose().position

    start, still = final_position([])
    before, pushed = final_position([{'kind': 'push', 'at': 1.0, 'for': 0.3,
                                      'force': [600.0, 0.0, 0.0]}])
    np.testing.assert_array_equal(before, start)          # nothing before its time
    assert np.linalg.norm(still[:2] - start[:2]) < 1e-3
    moved = pushed[:2] - before[:2]
    assert moved[0] > 0.03                                # along the force...
    assert abs(moved[1]) < 0.2 * moved[0]                 # ...in the world frame


@pytest.mark.sim
@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_a_yaw_torque_turns_the_rover_its_way(sign):
    from duaxel_control.sim.plant import DuAxelPlant

    scenario = parse_scenario({'ground': {'friction': 0.5}, 'sensors': {'profile': 'ideal'},
                               'faults': [{'kind': 'push', 'at': 0.5, 'for': 0.3,
                                           'torque': [0.0, 0.0, sign * 500.0]}]})
    with DuAxelPlant(scenario) as plant:
        plant.step(round(1.5 * plant.physics_rate))
        yaw = plant.roll_pitch_yaw()[2]
    assert sign * yaw > math.radians(1.0)


@pytest.mark.sim
def test_the_plant_gyro_reads_the_stuck_value_during_the_window():
    from duaxel_control.sim.plant import DuAxelPlant

    scenario = parse_scenario({'faults': [{'kind': 'gyro_stuck', 'at': 0.2, 'for': 0.2,
                                           'axis': 'z', 'value': -0.4}]})
    with DuAxelPlant(scenario) as plant:
        plant.set_wheel_commands([2.5, 1.5, 1.5, 2.5])      # a left turn: z reads > 0
        readings = []
        for _ in range(30):
            plant.step(4)
            readings.append((plant.time, plant.imu().angular_velocity[2]))
    inside = [w for t, w in readings if 0.2 <= t < 0.4]
    after = [w for t, w in readings if t >= 0.45]
    assert inside and all(w == -0.4 for w in inside)
    assert after and all(w > 0.0 for w in after)


# --- sensor dropouts in the closed loop -----------------------------------------------------
@pytest.mark.sim
@pytest.mark.usefixtures('closed_loop_on_shared_context')
@pytest.mark.parametrize('topic', ['joint_states', 'imu'])
def test_a_sensor_dropout_stops_the_wheels_and_the_rover_drives_on_after(topic, tmp_path):
    from duaxel_control.sim.run import run_scenario

    # 0.3 m/s on flat ground; the topic is silent from 4 s to 6 s. The controller's
    # sensor_timeout (0.5 s) stops the wheels at about 4.5 s; they turn again once it is back.
    path = tmp_path / f'dropout_{topic}.yaml'
    path.write_text(yaml.safe_dump({
        'name': f'dropout_{topic}', 'drive': {'linear': 0.3, 'duration': 9.0},
        # driving from the start (the start-up calibration's hold is not the case here)
        'controller': {'odom_startup_calibration': False},
        'faults': [{'kind': 'sensor_dropout', 'at': 4.0, 'for': 2.0, 'topic': topic}]}))
    record = run_scenario(path, 'on')
    t = np.array(record['t'])
    command = np.abs(np.array([record[f'cmd_{w}'] for w in
                               ('rear_left', 'rear_right', 'front_left', 'front_right')]))
    x = np.array(record['x'])
    heard = np.array(sorted(record[topic])) / 1e9
    assert not np.any((heard >= 4.0) & (heard < 6.0))      # nothing published in the window
    assert np.any(heard >= 6.0)
    assert np.all(command[:, (t > 3.0) & (t < 4.0)] > 0.5)  # driving before
    stopped = (t > 4.5 + 0.05) & (t < 6.0)
    assert np.all(command[:, stopped] == 0.0)              # the sensor timeout's zero command
    assert np.all(command[:, (t > 3.0) & (t <= 4.45)] > 0.5)  # not before the timeout
    assert np.all(command[:, t > 7.5] > 0.5)               # driving again after
    assert x[t > 8.9][0] - x[(t > 6.0)][0] > 0.3           # and it moves
    messages = [status.message for msg in record['diagnostics'] for status in msg.status]
    assert any(f'no {topic} for' in message for message in messages)
