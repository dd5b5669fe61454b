"""The closed loop without a middleware: the nodes' own logic, in the order ROS delivers it.

:class:`LibraryLoop` runs what :class:`~duaxel_control.sim.closed_loop.ClosedLoop` runs through
real topics — the plant as ``duaxel_sim`` drives it
(:class:`~duaxel_control.sim.plant_driver.PlantDriver`), the controller as ``duaxel_controller``
decides (:class:`~duaxel_control.controller_runtime.ControllerRuntime`) and the path follower
as ``duaxel_path_follower`` does (:class:`~duaxel_control.follower_runtime.FollowerRuntime`) —
in one process, handing each one the values the others' messages would carry. Messages are
plain objects with the messages' fields (the runtimes read attributes only), float64 throughout
as on the wire, so a run gives the summary of the ROS loop
(``test/test_library_loop.py`` checks it on several scenarios). It is what campaigns run: the
same figures at a fraction of the cost; the paper experiment and the node tests keep the ROS
loop.

One control period ``k``, as in the ROS loop:

1. the physics advances to ``t_k`` with the last wheel command;
2. the twist (the teleop's, or the follower's where its rate timer fires on its clock
   ``t_{k-1}``), ``joint_states`` and ``imu`` stamped ``t_k`` reach the controller, received at
   its clock ``t_{k-1}`` (the last ``/clock``);
3. ``/clock = t_k``: the controller steps at ``t_k``; its wheel command reaches the plant, its
   ``odom`` and ``heading_offset`` the follower (received at ``t_k``).
"""

from types import SimpleNamespace

from duaxel_control.controller_runtime import ControllerRuntime
from duaxel_control.follower_runtime import FollowerRuntime
from duaxel_control.interface import NS_PER_S
from duaxel_control.parameters import CONTROLLER, FOLLOWER, flatten_parameters
from duaxel_control.parameter_schema import ParameterError
from duaxel_control.sim.lockstep import period_steps, RateTimer
from duaxel_control.sim.modes import control_rate_of
from duaxel_control.sim.plant_driver import imu_covariances, plant_from_settings, PlantDriver
from duaxel_control.sim.record_row import sample_row
from duaxel_control.sim.sim_settings import SIM

_Message = SimpleNamespace


def _stamp(stamp_ns):
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return _Message(sec=sec, nanosec=nanosec)


def _vector(values):
    return _Message(x=values[0], y=values[1], z=values[2])


def _settings(schema, values, what):
    """``schema``'s settings from ``values`` as the node would declare them, or ParameterError."""
    values = {**schema.defaults(), **{name: schema.coerce(name, value)
                                      for name, value in values.items()
                                      if name in schema.by_name}}
    problems = schema.check(values)
    if problems:
        raise ParameterError(f'invalid parameters of {what}:\n  - ' + '\n  - '.join(problems))
    return schema.build(values)


class LibraryLoop:
    """One run of a scenario, as :class:`~duaxel_control.sim.closed_loop.ClosedLoop` without ROS.

    The arguments are ClosedLoop's (``stall_timeout`` and ``context`` mean nothing here);
    ``record`` keeps the sensor messages (``joint_states``, ``imu``, ``odom``: ``{stamp_ns:
    message}``) that the experiment's odometry columns replay. There are no topics to put in a
    bag: :attr:`recorded_topics` is empty.
    """

    def __init__(self, scenario_path, controller, *, physics_rate=240.0, seed=0, record=True,
                 follower=None, stall_timeout=None, context=None):
        self.record = record
        sim = _settings(SIM, {'scenario': str(scenario_path), 'lockstep': True,
                              'physics_rate': float(physics_rate), 'seed': seed}, 'duaxel_sim')
        self.scenario, plant = plant_from_settings(sim)
        self.sim = PlantDriver(plant, sim.plant.command_timeout)
        values = flatten_parameters(controller)
        self.control_rate = control_rate_of(values)
        self.controller = ControllerRuntime(
            _settings(CONTROLLER, values, 'duaxel_controller'),
            topics={'joint_states': '/joint_states', 'imu': '/imu'})
        self.physics_rate = float(physics_rate)
        self._period = 0
        self._clock_ns = 0        # the nodes' clock: the last /clock (none yet: 0)
        self.diagnostics, self.joint_states, self.imu, self.odom = [], {}, {}, {}
        #: Nothing is published: no topics, no counts, no bag; ``on_message`` is never called.
        self.recorded_topics, self.message_counts, self.on_message = {}, {}, None
        self._imu_sensors = None
        self._imu_covariances = None
        #: The :class:`FollowerRuntime` in the follow modes, else ``None``.
        self.follower = None
        if follower is not None:
            self._build_follower(follower)

    def _build_follower(self, values):
        settings = _settings(FOLLOWER, flatten_parameters(values), 'duaxel_path_follower')
        self.follower = FollowerRuntime(settings)
        self._follower_timer = RateTimer(settings.node.rate)
        frame = settings.node.odom_frame_id
        poses = [_Message(header=_Message(frame_id=frame), pose=_Message(
            position=_Message(x=float(x), y=float(y), z=0.0),
            orientation=_Message(x=0.0, y=0.0, z=0.0, w=1.0)))
            for x, y in self.scenario.waypoints_in_odom()]
        self.follower.receive_plan(_Message(header=_Message(frame_id=frame), poses=poses))
        if self.follower.follower.path is None:
            reason = self.follower.follower.step((0.0, 0.0, 0.0), 0.0).message
            raise ValueError(f'{self.scenario.name}: the path follower refused the scenario '
                             f'path: {reason}')

    def run_period(self, linear=0.0, angular=0.0, *, follow=False):
        """Advance one control period (see the module docstring); the period's stamp (ns).

        ``follow=True``: the follower decides the twist where its rate timer fires; otherwise
        the controller keeps its last one, as on the rover.
        """
        if follow and self.follower is None:
            raise ValueError('run_period(follow=True) needs a loop built with follower=')
        sim, controller = self.sim, self.controller
        sim.advance(period_steps(self._period, self.physics_rate, self.control_rate))
        self._period += 1
        received = self._clock_ns
        if not follow:
            controller.receive_twist(received, float(linear), float(angular))
        elif self._follower_timer.due(received):
            command = self.follower.step(received)
            controller.receive_twist(received, float(command.linear), float(command.angular))
        sample = sim.sample()
        stamp = sample.stamp_ns
        if 'joint_states' not in sample.dropped:
            joints = self._joint_state(sample)
            controller.receive_joint_state(received, joints)
            if self.record:
                self.joint_states[stamp] = joints
        if 'imu' not in sample.dropped:
            imu = self._imu(sample)
            controller.receive_imu(received, imu)
            if self.record:
                self.imu[stamp] = imu
        self._clock_ns = stamp                       # /clock = t_k: the timer fires
        try:
            output = controller.step(stamp)
        except Exception as error:  # noqa: BLE001 - as the node: a stop, never a crash
            output = controller.fail(error)
        sim.command(output.command)
        if output.odometry is not None:
            odom = self._odometry(stamp, output.odometry)
            if self.record:
                self.odom[stamp] = odom
            if self.follower is not None:
                self.follower.receive_odom(stamp, odom)
        if self.follower is not None:
            self.follower.receive_heading_offset(output.heading_offset)
        return stamp

    # --- the messages the nodes would exchange ----------------------------------------------
    def _joint_state(self, sample):
        return _Message(header=_Message(stamp=_stamp(sample.stamp_ns), frame_id=''),
                        name=sample.joint_names, position=sample.positions,
                        velocity=sample.velocities)

    def _imu(self, sample):
        sensors = self.sim.plant.sensors
        if sensors is not self._imu_sensors:
            self._imu_sensors, self._imu_covariances = sensors, imu_covariances(sensors)
        orientation, angular, linear = self._imu_covariances
        x, y, z, w = sample.orientation
        return _Message(
            header=_Message(stamp=_stamp(sample.stamp_ns), frame_id='base_link'),
            orientation=_Message(x=x, y=y, z=z, w=w), orientation_covariance=orientation,
            angular_velocity=_vector(sample.angular_velocity),
            angular_velocity_covariance=angular,
            linear_acceleration=_vector(sample.linear_acceleration),
            linear_acceleration_covariance=linear)

    def _odometry(self, stamp, state):
        node = self.controller.settings.node
        x, y, z, w = state.orientation
        return _Message(
            header=_Message(stamp=_stamp(stamp), frame_id=node.odom_frame_id),
            child_frame_id=node.base_frame_id,
            pose=_Message(pose=_Message(position=_Message(x=state.x, y=state.y, z=state.z),
                                        orientation=_Message(x=x, y=y, z=z, w=w))))

    # --- ClosedLoop's interface for the experiment ------------------------------------------
    def sample(self, stamp):
        """Ground truth and controller state now, as a dict of floats (``COLUMNS``)."""
        return sample_row(stamp, self.sim.plant, self.scenario, self.controller.last_result,
                          self.controller.last_command)

    def flush(self, spins=0):
        """Nothing is in flight without a middleware."""

    def close(self):
        """Free the plant (idempotent)."""
        plant = getattr(self.sim, 'plant', None)
        if plant is not None:
            plant.close()

    def __enter__(self):
        """Run inside a ``with`` block; :meth:`close` on exit."""
        return self

    def __exit__(self, *exc):
        """Close the loop."""
        self.close()
