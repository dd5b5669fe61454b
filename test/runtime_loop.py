"""The controller's runtime on the pybullet plant without ROS: the closed loop in plain calls.

One control period ``k`` as :class:`~duaxel_control.sim.closed_loop.ClosedLoop` runs it: the
physics advances to ``t_k`` with the last wheel command; the plant's measured ``joint_states``
and ``imu`` (the scenario's sensor model) stamped ``t_k`` go to
:class:`~duaxel_control.controller_runtime.ControllerRuntime` as plain message objects; its
step at ``t_k`` gives the next command. With a follower (a waypoints scenario) a
:class:`~duaxel_control.path_follower.PathFollower` decides the twist at its own rate on the
odometry and heading offset of the period before, as ``duaxel_path_follower`` does. The ground
truth only judges.
"""

import math
from types import SimpleNamespace as Msg

from duaxel_control.controller_runtime import ControllerRuntime
from duaxel_control.parameters import controller_parameters, flatten_parameters
from duaxel_control.path_follower import FollowerConfig, PathFollower

WHEELS = ('rear_left_wheel_joint', 'rear_right_wheel_joint', 'front_left_wheel_joint',
          'front_right_wheel_joint')


def _stamp(ns):
    return Msg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _vector(values):
    return Msg(x=float(values[0]), y=float(values[1]), z=float(values[2]))


class RuntimeLoop:
    """One scenario, one seed: :meth:`period` advances one control period.

    ``values``: controller parameter overrides on top of the shipped YAML and the scenario's
    ``controller:`` section; ``follower``: :class:`FollowerConfig` overrides (the
    controller's geometry, kp and steer limit are copied), or None to drive the scenario's
    twist.
    """

    def __init__(self, scenario, seed=0, values=None, follower=None, physics_rate=240.0):
        from duaxel_control.sim.plant import DuAxelPlant

        self.scenario = scenario
        self.plant = DuAxelPlant(scenario, physics_rate=physics_rate, seed=seed)
        merged = dict(controller_parameters())
        merged.update(flatten_parameters(scenario.controller or {}))
        merged.update(values or {})
        merged['control_trigger'] = 'manual'
        self.values = merged
        self.runtime = ControllerRuntime(merged)
        self.period_ns = round(1e9 / float(merged['control_rate']))
        self.physics_rate = physics_rate
        self.t_ns = 0
        self.follower = None
        if follower is not None:
            config = FollowerConfig(**{**dict(
                wheelbase=float(merged['wheelbase']),
                wheel_separation=float(merged['wheel_separation']), kp=float(merged['kp']),
                max_steer_angle=float(merged['max_steer_angle']),
                cruise_speed=float(scenario.drive.linear)), **follower})
            self.follower = PathFollower(config)
            start = scenario.start
            cos_yaw, sin_yaw = math.cos(start.yaw), math.sin(start.yaw)
            points = [(cos_yaw * (x - start.x) + sin_yaw * (y - start.y),
                       -sin_yaw * (x - start.x) + cos_yaw * (y - start.y))
                      for x, y in scenario.path.points]   # the plan in odom (the start pose)
            assert self.follower.set_path(points) is None
            self._follow_period_ns = 50_000_000
            self._next_follow_ns = self._follow_period_ns
            self._last_follow_ns = None
        self.twist = (0.0, 0.0)
        self.command = None               # the follower's latest FollowerCommand
        self.output = None

    def close(self):
        self.plant.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _messages(self):
        plant, stamp = self.plant, _stamp(self.t_ns)
        names, positions, velocities = plant.measured_joint_state()
        joints = Msg(header=Msg(stamp=stamp), name=list(names), position=positions.tolist(),
                     velocity=velocities.tolist())
        reading = plant.imu()
        sensors = plant.sensors
        q = reading.orientation_xyzw
        imu = Msg(header=Msg(stamp=stamp), orientation=Msg(x=q[0], y=q[1], z=q[2], w=q[3]),
                  orientation_covariance=[(sensors.imu_orientation_noise ** 2
                                           + sensors.imu_orientation_bias ** 2) or 1e-9] * 9,
                  angular_velocity=_vector(reading.angular_velocity),
                  angular_velocity_covariance=[1e-9] * 9,
                  linear_acceleration=_vector(reading.linear_acceleration),
                  linear_acceleration_covariance=[1e-9] * 9)
        return joints, imu

    def period(self, twist=None, follow=False):
        """One control period; returns the runtime's ``ControlOutput``."""
        command = self.output.command if self.output is not None else (0.0,) * 4
        self.plant.set_wheel_commands(command)
        received, self.t_ns = self.t_ns, self.t_ns + self.period_ns
        # The physics steps that bring the plant to t_k (240 Hz is 4.8 steps per 50 Hz period).
        self.plant.step(round(self.t_ns * self.physics_rate / 1e9) - self.plant.steps)
        if follow and self.follower is not None and self.t_ns >= self._next_follow_ns:
            state = self.runtime.odometry_state
            pose = (0.0, 0.0, 0.0) if state is None else (state.x, state.y, state.yaw)
            offset = 0.0 if self.output is None else self.output.heading_offset
            elapsed = (None if self._last_follow_ns is None
                       else (self.t_ns - self._last_follow_ns) / 1e9)
            self.command = self.follower.step(pose, 0.0, offset, elapsed)
            self._last_follow_ns = self.t_ns
            self._next_follow_ns += self._follow_period_ns
            self.twist = ((self.command.linear, self.command.angular)
                          if self.command.status == 'following' else (0.0, 0.0))
        elif twist is not None:
            self.twist = twist
        joints, imu = self._messages()
        runtime = self.runtime
        runtime.receive_twist(received, *self.twist)
        runtime.receive_joint_state(received, joints)
        runtime.receive_imu(received, imu)
        self.output = runtime.step(self.t_ns)
        return self.output

    def truth(self):
        """The ground truth in ``odom`` (the start pose): ``(x, y, z, yaw)``."""
        pose = self.plant.base_pose()
        start = self.scenario.start
        dx, dy = pose.position[0] - start.x, pose.position[1] - start.y
        cos_yaw, sin_yaw = math.cos(start.yaw), math.sin(start.yaw)
        yaw = self.plant.roll_pitch_yaw()[2] - start.yaw
        return (cos_yaw * dx + sin_yaw * dy, -sin_yaw * dx + cos_yaw * dy,
                pose.position[2], math.remainder(yaw, math.tau))
