"""The closed-loop runner: settings merged once, lockstep periods, determinism, a stalled node."""

import contextlib
import math
from types import SimpleNamespace

import pytest

from duaxel_control.parameters import controller_parameters
from duaxel_control.resources import scenario_path
from duaxel_control.sim.closed_loop import ClosedLoop, LoopStalled
from duaxel_control.sim.modes import control_rate_of, controller_values, FOLLOW_MODES, MODES
from duaxel_control.sim.scenario import load_scenario

FLAT = scenario_path('flat')


def scenario_with(**controller):
    return SimpleNamespace(controller=controller)


# ----------------------------------------------------------------------------------------------
# one merge: file defaults -> scenario -> mode


def test_values_start_from_the_parameter_file():
    values = controller_values(scenario_with())
    assert values == controller_parameters()
    assert values['linear.x.max_velocity'] == 1.0          # nested YAML arrives flattened


def test_scenario_overrides_the_file_and_the_mode_overrides_the_scenario():
    scenario = scenario_with(kp=0.7, roll_compensation=False, velocity_scaling=False)
    on = controller_values(scenario, 'on')
    assert on['kp'] == 0.7
    # Whatever a scenario says, ON is ON: the mode's switches come last.
    assert on['roll_compensation'] is True and on['velocity_scaling'] is True
    off = controller_values(scenario_with(roll_compensation=True), 'off')
    assert off['roll_compensation'] is False
    assert controller_values(scenario, None)['roll_compensation'] is False


def test_every_mode_differs_from_every_other():
    # The follow modes differ from on/off by the path follower, not by the controller.
    values = {mode: controller_values(scenario_with(), mode) for mode in MODES
              if mode not in FOLLOW_MODES}
    switches = {mode: (v['roll_compensation'], v['roll_compensation'] and v['steer_compensation'],
                       v['roll_compensation'] and v['velocity_scaling'])
                for mode, v in values.items()}
    assert switches == {'on': (True, True, True), 'off': (False, False, False),
                        'steer-only': (True, True, False), 'scaling-only': (True, False, True)}


def test_the_follow_modes_switch_the_controller_as_on_and_off():
    for follow, plain in (('follow-on', 'on'), ('follow-off', 'off')):
        assert controller_values(scenario_with(), follow) == \
            controller_values(scenario_with(), plain)


def test_dotted_scenario_overrides_reach_the_flattened_names():
    values = controller_values(scenario_with(**{'linear.x.max_velocity': 0.4}), 'on')
    assert values['linear.x.max_velocity'] == 0.4
    assert values['angular.z.max_velocity'] == 1.0


def test_defaults_can_replace_the_file_and_unknown_modes_are_refused():
    values = controller_values(scenario_with(), 'on', defaults={'kp': 0.2,
                                                                'linear': {'x': {'a': 1}}})
    assert values == {'kp': 0.2, 'linear.x.a': 1, **MODES['on']}
    assert control_rate_of(values) == 50.0                 # the schema's default
    assert control_rate_of({'control_rate': 25}) == 25.0
    with pytest.raises(ValueError, match='sideways'):
        controller_values(scenario_with(), 'sideways')


# ----------------------------------------------------------------------------------------------
# the loop itself


@contextlib.contextmanager
def loop(rate=50.0, **kwargs):
    # Driving from the first period: the loop's mechanics, not the start-up calibration's hold.
    values = dict(controller_values(load_scenario(FLAT), 'on'), control_rate=rate,
                  odom_startup_calibration=False)
    with ClosedLoop(FLAT, values, **kwargs) as closed_loop:
        try:
            yield closed_loop
        finally:
            # As run_scenario does: no endpoints left in the graph for the next test module.
            closed_loop.executor.shutdown()


def drive(closed_loop, periods):
    rows = []
    for _ in range(periods):
        stamp = closed_loop.run_period(0.1, 0.0)
        rows.append(closed_loop.sample(stamp))
    return rows


@pytest.mark.sim
def test_periods_step_the_physics_to_ceil_of_k_times_rate_ratio():
    with loop(rate=50.0, physics_rate=240.0) as closed_loop:
        steps, stamps = [], []
        for _ in range(10):
            steps.append(closed_loop.steps_per_period)
            stamps.append(closed_loop.run_period(0.1, 0.0))
        # 240 / 50 = 4.8 physics steps per period: 5, 5, 5, 5, 4, repeating (24 per 5).
        assert steps == [5, 5, 5, 5, 4] * 2
        assert [stamp / 1e9 for stamp in stamps] == pytest.approx(
            [math.ceil(k * 4.8) / 240.0 for k in range(1, 11)], abs=1e-9)
        assert closed_loop.sim.plant.steps == 48
        assert closed_loop.controller.steps == 10           # one control step per period
        # Every period's messages reached the recorder once each.
        counts = closed_loop.message_counts
        for topic in ('/cmd_vel', '/joint_states', '/imu', '/clock',
                      '/wheel_velocity_controller/commands'):
            assert counts[topic] == 10, topic


@pytest.mark.sim
def test_same_seed_same_run():
    with loop(seed=3) as first:
        a = drive(first, 60)
    with loop(seed=3) as second:
        b = drive(second, 60)
    assert a == b
    assert a[-1]['x'] > a[0]['x']                           # it did move


@pytest.mark.sim
def test_a_missing_node_raises_loop_stalled_naming_the_wait():
    with loop(stall_timeout=0.5) as closed_loop:
        drive(closed_loop, 2)
        # The controller leaves the executor: its timers and callbacks no longer run. The
        # loop still hands it its inputs (it takes them as the controller's poll timer would),
        # but no control step answers the clock.
        closed_loop.executor.remove_node(closed_loop.controller)
        # The events executor may still run a timer callback of the removed node queued
        # before the removal (the controller's input poll, every 2 ms): let it run now.
        closed_loop.flush()
        with pytest.raises(LoopStalled, match='wheel command of this control step'):
            closed_loop.run_period(0.1, 0.0)


@pytest.mark.sim
def test_a_controller_that_takes_no_input_stalls_the_loop_at_the_inputs(monkeypatch):
    with loop(stall_timeout=0.5) as closed_loop:
        drive(closed_loop, 2)
        # Its subscriptions take nothing (for its poll timer and the loop's own poll alike):
        # the loop waits for the inputs and says so.
        for subscription in closed_loop.controller.polled_subscriptions:
            monkeypatch.setattr(subscription, 'take', lambda: None)
        with pytest.raises(LoopStalled, match='controller to receive cmd_vel, joint_states'):
            closed_loop.run_period(0.1, 0.0)


@pytest.mark.sim
def test_the_ground_truth_and_the_odometry_coincide_at_the_start_pose_and_agree(context,
                                                                                tmp_path):
    # Both in odom, origin and x axis at the start pose (here off the world's): a bag or a
    # plot of /odom against /ground_truth/odom compares them directly.
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from duaxel_control.ros_conversions import stamp_to_ns
    path = tmp_path / 'turned.yaml'
    path.write_text(FLAT.read_text().replace('start: {x: 0.0, y: 0.0, yaw: 0.0}',
                                             'start: {x: 2.0, y: -1.0, yaw: 0.7}'))
    received = {'/odom': {}, '/ground_truth/odom': {}}

    def keep(topic, _time_ns, data):
        if topic in received:
            msg = deserialize_message(data, Odometry)
            received[topic][stamp_to_ns(msg.header.stamp)] = msg.pose.pose
    values = controller_values(load_scenario(path), 'on')
    with ClosedLoop(path, values, context=context) as closed_loop:
        try:
            closed_loop.on_message = keep
            for _ in range(1000):           # until the controller drives (past a start-up hold)
                closed_loop.run_period(0.3, 0.0)
                if closed_loop.controller.last_result is not None:
                    break
            for _ in range(150):                       # 3 s at 0.3 m/s
                closed_loop.run_period(0.3, 0.0)
            closed_loop.flush()
        finally:
            closed_loop.on_message = None
            closed_loop.executor.shutdown()
    stamps = sorted(set(received['/odom']) & set(received['/ground_truth/odom']))
    assert len(stamps) > 100

    def pose(topic, stamp):
        p, q = received[topic][stamp].position, received[topic][stamp].orientation
        return p.x, p.y, p.z, 2.0 * math.atan2(q.z, q.w)
    for stamp in (stamps[0], stamps[-1]):
        estimate, truth = pose('/odom', stamp), pose('/ground_truth/odom', stamp)
        assert estimate[:3] == pytest.approx(truth[:3], abs=0.02), stamp
        assert estimate[3] == pytest.approx(truth[3], abs=math.radians(0.5)), stamp
    assert pose('/ground_truth/odom', stamps[0]) == pytest.approx((0.0,) * 4, abs=0.005)
    assert pose('/ground_truth/odom', stamps[-1])[0] > 0.5         # it drove along odom x
