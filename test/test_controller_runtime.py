"""The controller's ROS-free runtime: garbage in any field of any input, never a crash or a NaN.

Messages are plain objects with the fields of ``sensor_msgs/JointState`` and ``sensor_msgs/Imu``
(the runtime reads attributes only). Each case is one the issue names, with the figure it must
meet; the property tests put any float into any field.
"""

import math
from types import SimpleNamespace as Msg

from hypothesis import example, given, settings, strategies as st
import pytest

from duaxel_control.controller_runtime import ControllerRuntime, ERROR, OK
from duaxel_control.parameters import CONTROLLER

JOINTS = ['rear_steer_joint', 'front_steer_joint', 'front_roll_joint', 'rear_left_wheel_joint',
          'rear_right_wheel_joint', 'front_left_wheel_joint', 'front_right_wheel_joint']
PERIOD_NS = 20_000_000
GRAVITY = 9.80665
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
HUGE = st.sampled_from([1e3, 1e6, 1e160, 1e300, 1.7e308, -1.7e308, 5e-324, math.nan, math.inf])


def stamp(ns):
    return Msg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def joint_state(ns, positions=(0.0,) * 7, velocities=(0.0,) * 7, names=JOINTS):
    return Msg(header=Msg(stamp=stamp(ns)), name=list(names), position=list(positions),
               velocity=list(velocities))


def imu(ns, gyro=(0.0, 0.0, 0.0), accel=(0.0, 0.0, GRAVITY), q=(0.0, 0.0, 0.0, 1.0)):
    vector = [Msg(x=float(v[0]), y=float(v[1]), z=float(v[2])) for v in (gyro, accel)]
    return Msg(header=Msg(stamp=stamp(ns)),
               orientation=Msg(x=q[0], y=q[1], z=q[2], w=q[3]),
               orientation_covariance=[1e-6] * 9, angular_velocity=vector[0],
               angular_velocity_covariance=[1e-6] * 9, linear_acceleration=vector[1],
               linear_acceleration_covariance=[1e-6] * 9)


class Loop:
    """Feeds the runtime one period at a time, as the node's callbacks and timer would."""

    def __init__(self, **values):
        # Driving from the first period: these cases are about inputs, not the start-up
        # calibration's hold (test_controller_runtime_calibration.py).
        self.runtime = ControllerRuntime(CONTROLLER.build({
            **CONTROLLER.defaults(), 'control_trigger': 'manual',
            'odom_startup_calibration': False, **values}))
        self.t = 0
        self.wheels = (0.0,) * 4
        self.speed = 0.0          # m/s the wheels drove in the last period

    def level_imu(self, ns, wheels):
        """A level, still-headed imu whose accelerometer sees the wheels' acceleration."""
        speed = 0.25 * sum(wheels) / 4
        acceleration = (speed - self.speed) / (PERIOD_NS / 1e9)
        self.speed = speed
        return imu(ns, accel=(acceleration, 0.0, GRAVITY))

    def period(self, *, joints=None, imu_msg=None, twist=(0.4, 0.0)):
        """One period: inputs stamped t + 20 ms (received at t), then the step at t + 20 ms."""
        received, self.t = self.t, self.t + PERIOD_NS
        good_imu = self.level_imu(self.t, self.wheels)
        self.runtime.receive_twist(received, *twist)
        self.runtime.receive_joint_state(received, joints if joints is not None else joint_state(
            self.t, velocities=(0.0, 0.0, 0.0, *self.wheels)))
        if imu_msg is not False:           # False: no imu this period
            self.runtime.receive_imu(received, imu_msg if imu_msg is not None else good_imu)
        output = self.runtime.step(self.t)
        self.wheels = output.command
        assert all(math.isfinite(v) for v in output.command), output
        assert math.isfinite(output.heading_offset)
        return output

    def run(self, periods, **inputs):
        return [self.period(**inputs) for _ in range(periods)]

    def estimators_finite(self):
        tilt = self.runtime.tilt.estimator
        state = self.runtime.odometry.state
        finite = [state.x, state.y, state.z, state.roll, state.pitch, state.yaw,
                  *state.gyro_bias, *state.linear, *state.angular]
        if tilt.roll is not None:
            finite += [tilt.roll, tilt.pitch]
        ground = self.runtime.controller._ground
        finite += [ground.roll, ground.pitch]
        return all(math.isfinite(v) for v in finite)


def test_a_steady_drive_runs_ok():
    loop = Loop()
    outputs = loop.run(100)
    assert outputs[-1].level == OK and outputs[-1].command[0] > 1.0


@pytest.mark.parametrize('gyro', [(1e300, 0.0, 0.0), (1.7e308, 0.0, 0.0), (0.0, 0.0, -1e160)],
                         ids=['x_1e300', 'x_1.7e308', 'z_-1e160'])
def test_a_huge_finite_gyro_reading_is_refused_and_the_rover_drives_again(gyro):
    loop = Loop()
    loop.run(50)
    bad = loop.period(imu_msg=imu(loop.t + PERIOD_NS, gyro=gyro))
    assert bad.level == ERROR and bad.command == (0.0,) * 4
    assert 'beyond gyro_range' in loop.runtime.supervisor.imu.error
    assert loop.estimators_finite()
    # good data again: the stop holds fault_hold_time (0.5 s), then the rover drives
    outputs = loop.run(40)
    first = next(k for k, out in enumerate(outputs) if out.level != ERROR)
    assert first * PERIOD_NS / 1e9 <= 0.5 + 0.04
    assert outputs[-1].level == OK and outputs[-1].command[0] > 0.0


@pytest.mark.parametrize('wheel', [1e160, 1e308, -1.7e308], ids=['1e160', '1e308', '-1.7e308'])
def test_a_huge_finite_wheel_velocity_is_refused_and_the_rover_drives_again(wheel):
    loop = Loop()
    loop.run(50)
    bad = loop.period(joints=joint_state(loop.t + PERIOD_NS,
                                         velocities=(0.0, 0.0, 0.0, wheel, 1.6, 1.6, 1.6)))
    assert bad.level == ERROR and 'wheel_velocity_limit' in bad.message
    assert loop.estimators_finite()
    outputs = loop.run(40)
    assert outputs[-1].level == OK and outputs[-1].command[0] > 0.0
    assert loop.estimators_finite()


def test_two_seconds_of_garbage_gyro_leave_no_trace_once_good_data_returns():
    # Rates of 1e3-1e6 rad/s for 2 s used to integrate the fused roll to 1140 rad.
    loop = Loop()
    loop.run(50)
    for k in range(100):
        rate = 10.0 ** (3 + 3 * k / 99)
        loop.period(imu_msg=imu(loop.t + PERIOD_NS, gyro=(rate, -rate, rate)))
        assert loop.estimators_finite()
    outputs = loop.run(100)
    assert outputs[-1].level == OK and outputs[-1].command[0] > 1.0
    tilt = loop.runtime.tilt.estimator
    assert abs(tilt.roll) < 1e-6 and abs(tilt.pitch) < 1e-3


def test_a_non_finite_tilt_is_unknown_not_level():
    from duaxel_control.ros_conversions import Tilt
    from duaxel_control.supervisor import Supervisor
    settings = CONTROLLER.build(CONTROLLER.defaults())
    supervisor = Supervisor(settings.supervision, settings.control, settings.limits)
    text = supervisor.receive_sensor('imu', 1, 1, Tilt(math.nan, 0.0, 0.0), None)
    assert supervisor.imu.value is None and 'tilt unknown' in text


def test_a_joint_listed_twice_is_refused():
    loop = Loop()
    names = JOINTS + ['front_steer_joint']
    out = loop.period(joints=joint_state(PERIOD_NS, positions=(0.0,) * 7 + (0.9,),
                                         velocities=(0.0,) * 8, names=names))
    assert out.level == ERROR and 'listed 2 times' in out.message


def test_a_message_missing_its_fields_is_refused_not_raised():
    loop = Loop()
    loop.run(10)
    assert loop.runtime.receive_imu(0, Msg(header=Msg(stamp=stamp(0)))) is not None
    assert loop.runtime.receive_joint_state(0, Msg()) is not None
    assert loop.period().level == ERROR



@settings(max_examples=300, deadline=None, derandomize=True)
@given(gyro=st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT),
       accel=st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT),
       q=st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT),
       positions=st.lists(ANY_FLOAT, min_size=7, max_size=7),
       velocities=st.lists(ANY_FLOAT, min_size=7, max_size=7),
       twist=st.tuples(ANY_FLOAT, ANY_FLOAT))
@example(gyro=(1.7e308, 0.0, 0.0), accel=(0.0, 0.0, GRAVITY), q=(0.0, 0.0, 0.0, 1.0),
         positions=[0.0] * 7, velocities=[0.0, 0.0, 0.0, 1e308, 0.0, 0.0, 0.0],
         twist=(1e-300, 1e-300))
def test_any_float_in_any_field_never_raises_nor_leaves_a_non_finite_state(
        gyro, accel, q, positions, velocities, twist):
    loop = Loop()
    loop.run(5)
    loop.period(joints=joint_state(loop.t + PERIOD_NS, positions, velocities),
                imu_msg=imu(loop.t + PERIOD_NS, gyro, accel, q), twist=twist)
    assert loop.estimators_finite()
    loop.run(3)
    assert loop.estimators_finite()


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.lists(st.tuples(HUGE, HUGE, HUGE), min_size=1, max_size=20))
def test_bursts_of_huge_gyro_values_never_leave_a_non_finite_tilt(rates):
    loop = Loop()
    loop.run(5)
    for rate in rates:
        loop.period(imu_msg=imu(loop.t + PERIOD_NS, gyro=rate))
        assert loop.estimators_finite()


def test_the_terrain_model_rides_on_the_odometry_and_says_why_it_falls_back():
    # 0.1 m/s (0.4 rad/s wheels) on level ground: the first footprint is assumed planar until
    # the rear wheels have rolled a wheelbase (1.2 m, 12 s), then the ground is the tracks'.
    loop = Loop()
    notes = [out.result.ground_note for out in loop.run(700, twist=(0.1, 0.0))
             if out.result is not None]
    assert any('start-up' in note for note in notes[:500])
    assert notes[-1] == '' and loop.runtime.last_result.ground_reference == 'terrain'
    assert loop.runtime.last_result.s_comp == pytest.approx((1.0,) * 4, abs=1e-6)
    left, right = loop.runtime.terrain.track_points()
    assert len(left) > 100 and len(right) > 100
    paper = Loop(ground_reference='contacts')
    paper.run(50, twist=(0.1, 0.0))
    assert paper.runtime.last_result.ground_reference == 'contacts'
    assert paper.runtime.last_result.ground_note == ''
