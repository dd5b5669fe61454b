"""The ROS-free input supervision: freshness, faults, the held stop, tracking, status log."""

import math

import numpy as np
import pytest

from duaxel_control.controller import ControllerConfig, DuAxelController, RoverState, StepResult
from duaxel_control.geometry import Geometry
from duaxel_control.input_checks import ClockWatch, TrackingMonitor
from duaxel_control.joint_layout import JointLayout
from duaxel_control.parameters import CONTROLLER
from duaxel_control.ros_conversions import JointSelection, Tilt
from duaxel_control.status import (ERROR, OK, reason_values, result_values, StatusLog, summary,
                                   WARN)
from duaxel_control.supervisor import Supervisor, SupervisorConfig

NS = 1_000_000_000
PERIOD_NS = NS // 50
JOINTS = JointSelection((0.0,) * 7, None)
LEVEL = Tilt(0.0, 0.0, 0.0)


def ns(t):
    return round(t * NS)


def supervisor_of(topics=None, **values):
    """A supervisor with the controller's default parameters changed by ``values``."""
    settings = CONTROLLER.build({**CONTROLLER.defaults(), **values})
    return Supervisor(settings.supervision, settings.control, settings.limits, topics=topics)


def reconfigure(supervisor, **values):
    settings = CONTROLLER.build({**CONTROLLER.defaults(), **values})
    supervisor.configure(settings.supervision, settings.control, settings.limits)


def fed(t=1.0, **values):
    """A supervisor that got good joint_states and imu stamped and received at ``t``."""
    supervisor = supervisor_of(**values)
    feed(supervisor, t)
    return supervisor


def feed(supervisor, t, stamp=None, joints=JOINTS, tilt=LEVEL, joint_error=None):
    stamp_ns = ns(t) if stamp is None else stamp
    supervisor.receive_sensor('joint_states', ns(t), stamp_ns, joints, joint_error)
    supervisor.receive_sensor('imu', ns(t), stamp_ns, tilt, None)


def test_fresh_inputs_give_no_fault_and_stale_ones_name_the_timeout():
    supervisor = fed(1.0)
    assert supervisor.faults(ns(1.5)) == []
    (joints, imu) = supervisor.faults(ns(1.6))
    assert 'no joint_states for 0.6 s (sensor_timeout 0.5 s)' in joints and 'no imu' in imu


def test_nothing_received_names_the_topic_to_check():
    supervisor = supervisor_of(topics={'joint_states': '/rover/joint_states'},
                               sensor_startup_grace=0.0)
    assert 'publishes /rover/joint_states' in supervisor.faults(0)[0]


def test_inputs_not_received_yet_are_awaited_for_the_start_up_grace_then_a_fault():
    supervisor = supervisor_of(topics={'joint_states': '/rover2/joint_states',
                                       'imu': '/rover2/imu'})     # 5 s by default
    start = ns(100.0)                  # the first step, not the clock's zero, starts the grace
    assert supervisor.faults(start) == []
    assert supervisor.waiting(start) == [
        'waiting for joint_states, imu (/rover2/joint_states, /rover2/imu): an ERROR in 5.0 s '
        '(sensor_startup_grace 5 s)']
    supervisor.receive_sensor('joint_states', start + ns(1.0), start + ns(1.0), JOINTS, None)
    assert supervisor.waiting(start + ns(1.0))[0].startswith('waiting for imu (/rover2/imu): '
                                                             'an ERROR in 4.0 s')
    assert supervisor.faults(start + ns(1.0)) == []
    later = start + ns(5.0)
    supervisor.receive_sensor('joint_states', later, later, JOINTS, None)
    assert supervisor.waiting(later) == []
    (fault,) = supervisor.faults(later)
    assert fault.startswith('no imu received yet: check that the IMU driver publishes /rover2/imu')


def test_the_start_up_grace_covers_only_inputs_never_received():
    supervisor = supervisor_of()
    feed(supervisor, 0.5)
    (joints, imu) = supervisor.faults(ns(1.5))              # stale within the grace: a fault
    assert 'no joint_states for 1.0 s' in joints and supervisor.waiting(ns(1.5)) == []
    jumped = supervisor_of()
    jumped.faults(ns(10.0))
    jumped.clock_jumped_back(ns(1.0))                          # a simulation reset
    assert len(jumped.faults(ns(1.0))) == 2 and jumped.waiting(ns(1.0)) == []


def test_a_reading_that_arrived_before_the_clock_ran_counts_from_the_first_step():
    # use_sim_time: a joint_states received before the first /clock arrives at node time 0.
    supervisor = supervisor_of()
    feed(supervisor, 0.0, stamp=ns(3.28))
    assert supervisor.faults(ns(3.3)) == [] and supervisor.waiting(ns(3.3)) == []
    assert 'no joint_states for 0.6 s' in supervisor.faults(ns(3.9))[0]


def test_a_publisher_the_subscription_cannot_match_is_named_instead_of_the_generic_hint():
    supervisor = supervisor_of(sensor_startup_grace=1.0)
    hint = 'imu publisher /imu_driver offers BEST_EFFORT: set sensor_qos: best_effort'
    supervisor.input_hints = {'imu': hint}
    assert supervisor.waiting(0)[1:] == [hint]
    assert supervisor.faults(ns(1.0))[1] == f'no imu received yet: {hint}'


@pytest.mark.parametrize('stamp_age, words', [
    (3.0, 'stamped 3.0 s ago'),                  # a hung driver re-publishing its last sample
    (1e6, 'stamped 1000000.0 s ago'),            # far past
    (-2.0, 'stamped 2.0 s in the future'),       # clocks apart
])
def test_a_fresh_arrival_with_an_old_or_future_stamp_is_stale(stamp_age, words):
    supervisor = supervisor_of()
    feed(supervisor, 10.0, stamp=ns(10.0 - stamp_age))
    faults = supervisor.faults(ns(10.0))
    assert len(faults) == 2 and words in faults[0] and 'sensor_freshness' in faults[0]


def test_arrival_freshness_ignores_the_stamps_for_drivers_that_do_not_stamp():
    supervisor = supervisor_of(sensor_freshness='arrival')
    feed(supervisor, 10.0, stamp=0)
    assert supervisor.faults(ns(10.0)) == []
    reconfigure(supervisor, sensor_freshness='stamp')
    assert 'not stamped (header.stamp 0)' in supervisor.faults(ns(10.0))[0]


def test_frozen_stamp_goes_stale_within_sensor_timeout_although_messages_keep_arriving():
    supervisor = supervisor_of()
    stale_at = None
    for k in range(100):                                   # 2 s of re-published old samples
        t = 1.0 + k * 0.02
        feed(supervisor, t, stamp=ns(1.0))
        if supervisor.faults(ns(t)) and stale_at is None:
            stale_at = t - 1.0
    assert stale_at is not None and stale_at <= 0.5 + 0.02


def test_unusable_reading_holds_the_stop_for_fault_hold_time():
    supervisor = fed()
    supervisor.receive_sensor('joint_states', ns(1.0), ns(1.0), None, 'joint x missing')
    assert 'joint_states unusable' in supervisor.faults(ns(1.0))[0]
    feed(supervisor, 1.01)                                 # good again at once
    assert 'stop held' in supervisor.faults(ns(1.02))[0]
    assert 'fault_hold_time' in supervisor.faults(ns(1.49))[0]
    feed(supervisor, 1.5)
    assert supervisor.faults(ns(1.5)) == []


def test_interleaved_garbage_gives_a_stop_not_stop_and_go():
    supervisor = fed()
    stopped = 0
    for k in range(1, 500):                                # 480 Hz, every second one bad
        t = 1.0 + k / 480
        error = 'position is nan' if k % 2 else None
        supervisor.receive_sensor('joint_states', ns(t), ns(t), None if error else JOINTS,
                                  error)
        supervisor.receive_sensor('imu', ns(t), ns(t), LEVEL, None)
        if k % 10 == 0:                                    # the 48 Hz control step
            stopped += bool(supervisor.faults(ns(t)))
    assert stopped == 49


def test_the_shortest_fault_hold_still_stops_garbage_interleaved_every_tenth_second():
    # fault_hold_time 0 is refused (it let 57 % of the steps drive under interleaved
    # garbage); at the shortest hold, 0.1 s, garbage every 0.1 s between good readings at
    # 50 Hz stops every step, and the rover may drive 0.1 s after the last of it.
    assert CONTROLLER.validate_change(CONTROLLER.defaults(), {'fault_hold_time': 0.0})[0] \
        is None
    supervisor = fed(fault_hold_time=0.1)
    stopped = []
    for k in range(1, 100):
        t = 1.0 + 0.02 * k
        if k % 5 == 0:
            supervisor.receive_sensor('imu', ns(t), ns(t), None, 'quaternion is zero')
        else:
            feed(supervisor, t)
        stopped.append(bool(supervisor.faults(ns(t))))
    assert all(stopped[4:])          # from the first garbage on
    for k in range(1, 10):
        t = 2.98 + 0.02 * k
        feed(supervisor, t)
        assert bool(supervisor.faults(ns(t))) == (t < 2.9 + 0.1 - 1e-9)


@pytest.mark.parametrize('roll, pitch, tipping', [
    (0.3, 0.2, False), (1.5, 0.0, True), (0.0, -1.55, True), (0.0, math.pi / 2, True),
    (0.6, 0.6, True),                        # each below max_tilt 0.8, together 0.83 rad
])
def test_tilt_beyond_max_tilt_is_tipping(roll, pitch, tipping):
    supervisor = supervisor_of()
    log = supervisor.receive_sensor('imu', 0, 0, Tilt(roll, pitch, 0.0), None)
    assert (log is not None and 'tipping' in log and 'max_tilt 0.8 rad' in log) == tipping
    assert (supervisor.imu.value is None) == tipping


def test_clock_jump_back_forgets_inputs_from_the_old_timeline_and_the_hold():
    supervisor = fed(5.0)
    supervisor.receive_twist(ns(5.0), (0.3, 0.0), None)
    supervisor.receive_sensor('imu', ns(5.0), ns(5.0), None, 'bad')
    supervisor.clock_jumped_back(ns(0.1))
    assert supervisor.command(ns(0.1)) == ((0.0, 0.0), False, None)
    assert 'since the clock jumped back' in supervisor.faults(ns(0.1))[0]
    feed(supervisor, 0.12)
    assert supervisor.faults(ns(0.12)) == []


def test_stamped_twist_older_than_the_timeout_is_refused_and_a_future_one_warns():
    supervisor = supervisor_of()
    text = supervisor.receive_twist(ns(10.0), (0.3, 0.0), None, stamp_ns=ns(9.0))
    assert 'stamped 1.00 s ago' in text and supervisor.cmd.value is None
    text = supervisor.receive_twist(ns(10.0), (0.3, 0.0), None, stamp_ns=ns(12.0))
    assert 'in the future' in text and supervisor.command(ns(10.4))[0] == (0.3, 0.0)
    assert supervisor.command(ns(10.6))[1] is False          # aged from its arrival


def _result(**flags):
    base = dict(wheel_speeds=np.zeros(4), steer_nominal=(0.0, 0.0), steer_target=(0.0, 0.0),
                s_comp=(1.0,) * 4, newton_iterations=1, newton_converged=True,
                heading_offset=0.0, steer_saturated=False, wheel_saturated=False)
    return StepResult(**{**base, **flags})


def test_judge_orders_errors_before_warnings_and_says_what_it_does():
    supervisor = supervisor_of()
    assert supervisor.judge(0, _result(), (0.2, 0.0), True, 0.0, True) == (OK, 'running')
    level, text = supervisor.judge(0, _result(wheel_saturated=True), (0.2, 0.0), True, 0.0,
                                   True, tracking=[(ERROR, 'wheel rear_left not following')])
    assert level == ERROR and text.startswith('wheel rear_left') and 'max_wheel_speed' in text
    level, text = supervisor.judge(0, _result(), (0.0, 0.0), False, 0.7, True)
    assert level == WARN and 'cmd_vel lost' in text
    supervisor.graph_warning = 'set use_stamped_vel: true'
    assert supervisor.judge(0, _result(), (0.2, 0.0), True, 0.0, True)[0] == WARN


def test_tracking_monitor_warns_then_errors_naming_the_wheel_and_forgets_on_recovery():
    monitor = TrackingMonitor(SupervisorConfig())    # 1 rad/s, WARN 0.4 s, ERROR 0.8 s
    command, measured = (2.0, 2.0, 2.0, 2.0), (2.0, 2.0, 0.0, 2.1)
    levels = []
    for k in range(50):
        verdicts = monitor.update(k * PERIOD_NS, command, measured)
        levels.append(max((level for level, _ in verdicts), default=OK))
        assert all('front_left' in reason for _, reason in verdicts)
    assert levels.index(WARN) == 20 and levels.index(ERROR) == 40
    assert monitor.update(50 * PERIOD_NS, command, command) == []
    assert monitor.update(51 * PERIOD_NS, command, measured) == []      # starts over
    assert monitor.update(52 * PERIOD_NS, command, None) == []          # no velocities sent


def test_status_log_logs_changes_once_and_throttles_a_flapping_status():
    log = StatusLog(min_interval=1.0)
    lines = []
    for k in range(100):                                # ERROR/OK flapping every 10 ms
        level, text = (ERROR, 'imu unusable') if k % 2 else (OK, 'running')
        lines.append(log.update(level, text, k * 0.01))
    logged = [line for line in lines if line]
    assert logged == [(ERROR, 'imu unusable'), (OK, 'recovered: running')]
    assert log.update(OK, 'running', 1.4) == (OK, 'recovered: running')     # a second on
    assert log.update(ERROR, 'imu unusable', 1.45) == (ERROR, 'imu unusable')


def test_diagnostic_values_follow_every_step_result_field():
    controller = DuAxelController(ControllerConfig(Geometry(1.2, 1.0, 0.25, 0.15)))
    result = controller.step(0.3, 0.1, RoverState(0.0, 0.0, 0.05, 0.02, 0.01), 0.02)
    values = result_values(result)
    for name in StepResult._fields:
        if name != 'wheel_speeds':
            assert any(key == name or key.startswith(name + '_') for key in values), name
    assert values['s_comp_front_right'] == result.s_comp[3]
    assert values['steer_target_rear'] == result.steer_target[0]


def test_long_status_texts_are_cut_for_the_wire_and_kept_whole_in_parts():
    reasons = ['x' * 300, 'second reason']
    message, parts = summary('; '.join(reasons))
    assert len(message) <= 128 and message.endswith('(+1 more)') and parts == reasons
    values = reason_values(parts)
    assert all(len(v) <= 128 for v in values.values())
    assert ''.join(v for k, v in values.items() if k.startswith('reason_1')) == reasons[0]


def test_joint_layout_names_the_positions():
    layout = JointLayout()
    positions = (0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 0.0)
    assert layout.steer(positions) == (0.1, -0.2) and layout.front_roll(positions) == 0.3
    assert layout.wheel_joints == CONTROLLER.defaults()['wheel_joints']


def test_clock_watch_reports_a_stopped_clock_after_the_wall_delay():
    watch = ClockWatch(after=3.0)
    assert [watch.check(0, t) for t in (0.0, 1.0, 2.9)] == [None, None, None]
    assert watch.check(0, 3.0) == 3.0
    assert watch.check(1, 4.0) is None and watch.check(1, 6.9) is None
