"""Faults in the closed loop: sensor dropout, teleop loss, node restarts, Newton failure.

Controller (``use_sim_time``, control timer), the pybullet plant (lockstep) and a teleop/probe
node run on one executor in a private context and talk over real topics, in the order of
:mod:`duaxel_control.sim.closed_loop`: per control period the plant advances, teleop publishes
``cmd_vel``, the plant publishes its sensors, then ``/clock``, and the rig waits for that step's
wheel command. A fault is a change to that script (a sensor not published, teleop silent, a node
destroyed and created again, a doctored IMU message). Time only moves when the plant steps.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist
import numpy as np
import pytest
from rcl_interfaces.msg import Log
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu

from controller_rig import rig_factory_fixture
from duaxel_control.controller_node import DuAxelControllerNode
from duaxel_control.resources import scenario_path
from duaxel_control.sim.sim_node import DuAxelSimNode

pytestmark = pytest.mark.sim

PHYSICS_RATE = 240.0
CONTROL_RATE = 50.0
PERIOD = 1.0 / CONTROL_RATE
WALL_TIMEOUT = 10.0
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
_NS = 1_000_000_000


def _imu_message(roll, pitch):
    """An Imu message with the orientation Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    msg = Imu()
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = \
        sr * cp, cr * sp, -sr * sp, cr * cp
    return msg


class Loop:
    """Plant + controller + teleop in lockstep, with hooks to break the loop on purpose.

    ``records`` holds one dict per control period: ``t`` (s), ``command`` (the plant's active
    wheel targets, rad/s), ``stepped`` (a control step ran), ``twist`` (the controller's limited
    twist), ``status`` (level, message), ``ages`` (s, from the diagnostics), ``x`` and ``speed``
    (ground truth, m and m/s).
    """

    def __init__(self, context, scenario='flat', **controller_params):
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        # Driving from the start: these cases are about faults, not the start-up gyro
        # calibration's hold (test_controller_runtime_calibration.py, test_ros_run.py).
        self.controller_params = {'use_sim_time': True, 'odom_startup_calibration': False,
                                  **controller_params}
        self.teleop = rclpy.create_node('reliability_teleop', context=context)
        self.cmd_pub = self.teleop.create_publisher(Twist, 'cmd_vel', 10)
        self.logs = []
        self.teleop.create_subscription(Log, '/rosout', self.logs.append, 1000)
        self.executor.add_node(self.teleop)
        self.scenario = str(scenario_path(scenario))
        self.sim = self.controller = None
        self.start_sim()
        self.start_controller()
        self.records = []

    # --- nodes -----------------------------------------------------------------------------
    def start_sim(self):
        self.sim = DuAxelSimNode(context=self.context, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('scenario', value=self.scenario),
            Parameter('physics_rate', value=PHYSICS_RATE),
            # noiseless sensors: the ramp-from-rest bounds below are exact
            Parameter('sensors.profile', value='ideal')])
        self.executor.add_node(self.sim)
        self.period = 0
        self._wait_for_matching()

    def stop_sim(self):
        self.executor.remove_node(self.sim)
        self.sim.destroy_node()
        self.sim = None

    def start_controller(self):
        self.controller = DuAxelControllerNode(context=self.context, parameter_overrides=[
            Parameter(name, value=value) for name, value in self.controller_params.items()])
        self.executor.add_node(self.controller)
        self._wait_for_matching()

    def stop_controller(self):
        self.executor.remove_node(self.controller)
        self.controller.destroy_node()
        self.controller = None

    def close(self):
        for node in (self.controller, self.sim):
            if node is not None:
                self.executor.remove_node(node)
                node.destroy_node()
        self.executor.remove_node(self.teleop)
        self.teleop.destroy_node()
        self.executor.shutdown()

    def _wait_for_matching(self):
        if self.sim is None or self.controller is None:
            return
        sim, ctl = self.sim, self.controller
        self.spin_until(lambda: (
            self.cmd_pub.get_subscription_count() >= 1
            and sim.count_subscribers('joint_states') >= 1 and sim.count_subscribers('imu') >= 1
            and sim.count_subscribers('/clock') >= 1
            and sim.count_publishers('wheel_velocity_controller/commands') >= 1
            and ctl.count_publishers('joint_states') >= 1
            and ctl.count_publishers('/clock') >= 1
            and self.teleop.count_publishers('/rosout') >= 2), 'matching')

    def spin_until(self, condition, what):
        deadline = time.monotonic() + WALL_TIMEOUT
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.executor.spin_once(timeout_sec=0.01)

    # --- one control period ------------------------------------------------------------------
    def run_period(self, cmd=(0.0, 0.0), *, joints=True, imu=True, imu_msg=None):
        """One period; ``cmd=None`` is a silent teleop, ``joints``/``imu`` False a dropout."""
        sim, ctl = self.sim, self.controller
        k = self.period
        steps = (math.ceil((k + 1) * PHYSICS_RATE / CONTROL_RATE)
                 - math.ceil(k * PHYSICS_RATE / CONTROL_RATE))
        sim.advance(steps)
        self.period += 1
        t_ns = sim.sim_time_ns()
        if ctl is not None:
            counts = dict(ctl.input_counts())
        if cmd is not None:
            twist = Twist()
            twist.linear.x, twist.angular.z = float(cmd[0]), float(cmd[1])
            self.cmd_pub.publish(twist)
        if ctl is not None:
            counts['cmd_vel'] += cmd is not None
            counts['joint_states'] += joints
            counts['imu'] += imu or imu_msg is not None
        self._publish_sensors(joints, imu, imu_msg, t_ns)
        if ctl is not None:
            self.spin_until(lambda: ctl.input_counts() == counts, 'the controller inputs')
            published = ctl.commands_published
        handled = sim.commands_received + sim.commands_rejected
        sim.publish_clock()
        stepped = False
        if ctl is not None:
            self.spin_until(lambda: ctl.get_clock().now().nanoseconds == t_ns, '/clock')
            # The control timer is ready once the clock passed its time (not at the tick of a
            # clock jump, which resets it): give the executor a few turns to run it (the
            # controller's wall timers, the cmd_vel poll among them, may take some).
            for _ in range(20):
                if ctl.commands_published > published:
                    break
                self.executor.spin_once(timeout_sec=0.0)
            stepped = ctl.commands_published > published
            if stepped:
                self.spin_until(lambda: sim.commands_received + sim.commands_rejected
                                > handled, 'the wheel command')
        pose = sim.plant.base_pose()
        record = {'t': t_ns / _NS, 'command': np.array(sim.plant.wheel_commands, dtype=float),
                  'stepped': stepped, 'x': float(pose.position[0]),
                  'speed': float(np.linalg.norm(pose.linear_velocity[:2]))}
        if ctl is not None:
            values = {kv.key: kv.value for kv in ctl.diagnostic_status().values}
            record.update(twist=ctl.last_twist, status=ctl.status, values=values,
                          published=np.array(ctl.last_command))
        self.records.append(record)
        return record

    def _publish_sensors(self, joints, imu, imu_msg, t_ns):
        sim = self.sim
        saved = sim._joint_pub.publish, sim._imu_pub.publish
        try:
            if not joints:
                sim._joint_pub.publish = lambda msg: None
            if not imu or imu_msg is not None:
                sim._imu_pub.publish = lambda msg: None
            sim.publish_sensors()
        finally:
            sim._joint_pub.publish, sim._imu_pub.publish = saved
        if imu_msg is not None:
            imu_msg.header.stamp.sec, imu_msg.header.stamp.nanosec = divmod(t_ns, _NS)
            saved[1](imu_msg)

    def run(self, seconds, cmd=(0.0, 0.0), **faults):
        return [self.run_period(cmd, **faults) for _ in range(round(seconds * CONTROL_RATE))]

    def log_lines(self, node, words, level):
        return [m.msg for m in self.logs if m.name == node and words in m.msg
                and m.level == level]

    def wait_for_log(self, node, words, level):
        self.spin_until(lambda: self.log_lines(node, words, level), f'a log line {words!r}')
        return self.log_lines(node, words, level)[0]


loop_factory = rig_factory_fixture(Loop)


def age(record, name):
    return float(record['values'][f'{name}_age'])


def assert_ramps_from_rest(records, acceleration=0.5):
    """The limited linear speed grows from 0 by at most ``acceleration * dt`` per step."""
    stepped = [r for r in records if r['stepped']]
    while stepped and stepped[0]['twist'][0] == 0.0:   # fault steps before the data is back
        stepped.pop(0)
    t = np.array([r['t'] for r in stepped])
    linear = np.array([r['twist'][0] for r in stepped])
    dt = np.minimum(np.diff(t), 2 * PERIOD)          # the limiter's dt cap
    assert 0.0 < linear[0] <= acceleration * 2 * PERIOD + 1e-12
    assert np.all(np.diff(linear) <= acceleration * dt + 1e-12)
    return stepped


# --- sensor dropout -------------------------------------------------------------------------
@pytest.mark.parametrize('sensor', ['joint_states', 'imu'])
def test_sensor_dropout_stops_within_one_period_and_resumes_through_the_ramp(loop_factory,
                                                                               sensor):
    loop = loop_factory()
    loop.run(1.5, cmd=(0.2, 0.0))                    # 0.5 m/s^2: at 0.2 m/s after 0.4 s
    assert loop.records[-1]['twist'][0] == pytest.approx(0.2)
    dropout = loop.run(1.0, cmd=(0.2, 0.0), **{'joints' if sensor == 'joint_states' else 'imu':
                                               False})
    moving = [r for r in dropout if age(r, sensor) <= 0.5]
    stopped = [r for r in dropout if age(r, sensor) > 0.5]
    assert moving and stopped
    assert all(np.all(r['command'] > 0.0) for r in moving)
    # the first step past sensor_timeout stops the wheels: within one control period of it
    first = stopped[0]
    assert 0.5 < age(first, sensor) <= 0.5 + PERIOD + 1e-9
    assert all(np.all(r['command'] == 0.0) for r in stopped)
    level, message = first['status']
    assert level == ERROR and f'no {sensor} for' in message and 'sensor_timeout 0.5 s' in message
    loop.wait_for_log('duaxel_controller', f'no {sensor} for', Log.ERROR)
    assert dropout[-1]['speed'] < 0.02              # the rover really stopped
    # Data back: from rest through the acceleration limit, no jump.
    resumed = loop.run(1.0, cmd=(0.2, 0.0))
    assert_ramps_from_rest(resumed)
    commands = np.array([r['published'] for r in resumed])
    # wheel rad/s may grow by a * dt / r per step (dt <= 1/48 s here), plus a little feedback
    assert np.all(np.abs(np.diff(np.vstack([np.zeros(4), commands]), axis=0))
                  <= 0.5 / 48 / 0.25 + 0.01)
    assert resumed[-1]['status'] == (OK, 'running')
    loop.wait_for_log('duaxel_controller', 'recovered', Log.INFO)


# --- teleop link loss -----------------------------------------------------------------------
def test_teleop_loss_brakes_to_zero_within_the_timeout_plus_the_deceleration_time(
        loop_factory):
    loop = loop_factory()
    loop.run(2.0, cmd=(0.3, 0.0))
    assert loop.records[-1]['twist'][0] == pytest.approx(0.3)
    t_last = loop.records[-1]['t']                   # the last cmd_vel went out with this period
    silent = loop.run(2.0, cmd=None)
    # Received at the clock of the previous period; 0.5 s timeout; 0.3 m/s at 1 m/s^2 = 0.3 s.
    deadline = t_last - PERIOD + 0.5 + 0.3 / 1.0 + PERIOD
    holding = [r for r in silent if r['t'] <= t_last - PERIOD + 0.5 + 1e-9]
    assert all(r['twist'][0] == pytest.approx(0.3) for r in holding)
    after = [r for r in silent if r['t'] >= deadline - 1e-9]
    assert all(np.all(r['command'] == 0.0) for r in after)
    linear = np.array([r['twist'][0] for r in silent])
    dt = np.diff([r['t'] for r in silent])
    assert np.all(np.diff(linear) >= -1.0 * dt - 1e-12)          # braking, not a jump
    assert np.all(np.diff(linear) <= 1e-12)
    assert silent[-1]['speed'] < 0.02
    braking = [r for r in silent if r['twist'][0] > 0.0 and r['t'] > t_last + 0.5]
    assert braking and all(r['status'][0] == WARN and 'cmd_vel lost' in r['status'][1]
                           for r in braking)
    loop.wait_for_log('duaxel_controller', 'cmd_vel lost', Log.WARN)
    level, message = silent[-1]['status']
    assert level == OK and 'no cmd_vel for' in message and 'standing still' in message
    # the controller keeps publishing (zeros): the plant's own command timeout never fires
    assert all(r['stepped'] for r in silent)
    loop.run(1.0, cmd=(0.3, 0.0))
    assert loop.records[-1]['twist'][0] == pytest.approx(0.3)


# --- restarts -------------------------------------------------------------------------------
def test_plant_restart_while_the_controller_runs_recovers_by_itself(loop_factory):
    loop = loop_factory()
    loop.run(2.0, cmd=(0.3, 0.0))
    x_before = loop.records[-1]['x']
    assert x_before > 0.3
    loop.stop_sim()
    loop.start_sim()                                 # simulated time starts again at 0
    after = loop.run(2.0, cmd=(0.3, 0.0))
    assert after[0]['t'] < 0.1
    # rcl resets the control timer at the jump (no step at that tick) and re-phases it to the
    # jump time, so on this 1/240 s plant grid about one lockstep period in five has no step.
    assert not after[0]['stepped']
    assert sum(r['stepped'] for r in after) >= 0.75 * len(after)
    for r in after:
        assert np.all(np.isfinite(r['published']))
    assert_ramps_from_rest(after)                    # from rest, not from the old 0.3 m/s
    assert after[-1]['status'] == (OK, 'running')
    assert after[-1]['x'] > 0.3                     # the new rover drives
    loop.wait_for_log('duaxel_controller', 'clock jumped back', Log.WARN)


def test_plant_restart_with_teleop_gone_does_not_drive_on_the_old_cmd_vel(loop_factory):
    # Before the fix the last cmd_vel, received at t = 3 s of the old timeline, had a negative
    # age after the restart and was taken as fresh for 3.5 s: the new rover drove away.
    loop = loop_factory()
    loop.run(3.0, cmd=(0.3, 0.0))
    loop.stop_sim()
    loop.start_sim()
    after = loop.run(2.0, cmd=None)
    assert all(np.all(r['command'] == 0.0) for r in after)
    assert all(r['twist'] == (0.0, 0.0) for r in after if r['stepped'])
    assert abs(after[-1]['x']) < 0.01
    assert 'no cmd_vel received yet' in after[-1]['status'][1]


def test_controller_restart_while_the_plant_runs_recovers_by_itself(loop_factory):
    loop = loop_factory()
    loop.run(2.0, cmd=(0.3, 0.0))
    loop.stop_controller()
    gone = loop.run(1.0, cmd=(0.3, 0.0))            # teleop still talking, nobody listening
    # the plant's own command_timeout (0.5 s simulated) stops the wheels
    assert np.all(gone[int(0.4 * CONTROL_RATE)]['command'] > 0.0)
    assert all(np.all(r['command'] == 0.0) for r in gone[int(0.6 * CONTROL_RATE):])
    loop.wait_for_log('duaxel_sim', 'no wheel command for 0.5 s', Log.WARN)
    loop.start_controller()
    back = loop.run(2.0, cmd=(0.3, 0.0))
    stepped = assert_ramps_from_rest(back)
    assert len(stepped) >= 0.75 * len(back)
    assert back[-1]['status'] == (OK, 'running')
    assert back[-1]['speed'] > 0.25
    assert all(np.all(np.isfinite(r['published'])) for r in back)


# --- Newton non-convergence -----------------------------------------------------------------
def test_newton_non_convergence_falls_back_is_flagged_and_commands_stay_finite(loop_factory):
    loop = loop_factory(max_tilt=math.pi / 2)      # the default max_tilt stops at this tilt
    loop.run(1.0, cmd=(0.2, 0.05))
    good = loop.records[-1]
    assert good['values']['newton_converged'] == 'true'
    # An extreme (but plausible, |roll| < 90 deg) tilt: Alg. 1 cannot solve it in 10 iterations.
    extreme = loop.run(0.2, cmd=(0.2, 0.05), imu_msg=_imu_message(1.4, 1.4))
    for r in extreme:
        values = r['values']
        assert values['newton_converged'] == 'false' and values['newton_iterations'] == '10'
        level, message = r['status']
        assert level == WARN and 'steer compensation did not converge' in message
        assert 'last good solution' in message
        assert np.all(np.isfinite(r['published']))
        assert np.all(np.abs(r['published']) <= 10.0)
        # fallback: the last good correction carried onto the (unchanged) nominal steer
        for axel in ('rear', 'front'):
            assert float(values[f'steer_target_{axel}']) == pytest.approx(
                float(good['values'][f'steer_target_{axel}']), abs=1e-5)
    loop.wait_for_log('duaxel_controller', 'did not converge', Log.WARN)
    back = loop.run(0.2, cmd=(0.2, 0.05))
    assert back[-1]['values']['newton_converged'] == 'true'
    assert back[-1]['status'][0] == OK
