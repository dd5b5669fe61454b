"""ROS 2 node ``duaxel_controller``: a thin adapter around :class:`ControllerRuntime`.

Topics (relative names, so a namespace or remapping moves them):

- in ``cmd_vel`` (``geometry_msgs/Twist``, or ``TwistStamped`` with ``use_stamped_vel``),
  ``joint_states`` (``sensor_msgs/JointState``), ``imu`` (``sensor_msgs/Imu``);
- out ``wheel_velocity_controller/commands`` (``std_msgs/Float64MultiArray``, rad/s,
  ``[rear_left, rear_right, front_left, front_right]``) every control step, ``odom``
  (``nav_msgs/Odometry``), ``heading_offset`` (``std_msgs/Float64``, rad: Eq. 9's ``alpha -
  psi``, the heading the Axels are steered to less the body yaw; 0 without steer compensation)
  after each step, ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``,
  ``diagnostics_rate``), and the terrain model on ``terrain/contact_points`` and
  ``terrain/surface`` (:mod:`~duaxel_control.terrain_publisher`, ``terrain_publish_rate``).

Every decision is the ROS-free
:class:`~duaxel_control.controller_runtime.ControllerRuntime`'s: the input poll (a wall timer
and each step, a bounded number of takes per input, so no flood can starve the control timer)
hands it the messages (a message too large or not deserialisable is dropped unread), the
control timer asks it for one step and publishes what it returns; this node declares the
parameters, logs and publishes. Nothing escapes a step: any exception gives a zero command, an
ERROR naming it and a logged traceback. Time is the node's clock throughout, so
``use_sim_time`` runs it on ``/clock``; a wall-clock timer notices a ``/clock`` that does not
move and a ``cmd_vel`` publisher of the other type.

Safety behaviour, diagnostics and the parameters are documented in ``docs/controller.md``.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from rclpy.type_support import check_is_valid_msg_type
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, Float64MultiArray

from duaxel_control.controller_runtime import ControllerRuntime
from duaxel_control.input_checks import ClockWatch
from duaxel_control.interface import (COMMAND_TOPIC, CONTROLLER_TOPICS, HEADING_OFFSET_TOPIC,
                                      NS_PER_S)
from duaxel_control.node_exit import node_usage, wants_help
from duaxel_control.node_runner import run_until_stopped
from duaxel_control.odometry_publisher import OdometryPublisher
from duaxel_control.terrain_publisher import TerrainPublisher
from duaxel_control.parameters import CONTROLLER, ParameterError
from duaxel_control.resources import shipped_or_share_path
from duaxel_control.ros_parameters import declare_and_watch, node_arguments
from duaxel_control.ros_conversions import stamp_to_ns
from duaxel_control.status import (ERROR, OK, reason_values, result_values, shown, StatusLog,
                                   summary, WARN)

NODE_NAME = 'duaxel_controller'
STATUS_NAME = 'duaxel_controller: control'
#: Wall seconds without a moving /clock (use_sim_time) before the WARN.
CLOCK_WARN_AFTER = 3.0
#: Wall period of the clock and graph checks, s.
WALL_CHECK_PERIOD = 1.0
#: Wall period at which the inputs are taken, s (and at each step); a message's receipt time
#: is its take's. Short, because a lockstep runner waits for the take before each step, and
#: shorter than a sensor's period, so that at normal rates every sample is read.
INPUT_POLL_PERIOD = 0.002
#: cmd_vel messages taken per poll at most, the newest used (the middleware holds one: depth 1).
CMD_VEL_TAKES = 4
#: joint_states / imu messages taken per poll at most, each read in order: whatever the
#: publishers' rate, at most this many per input and poll (the middleware holds one: depth 1).
SENSOR_TAKES = 2
#: Supervisor level -> DiagnosticStatus level (a byte).
_LEVELS = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}
_TYPE_NAMES = {Twist: 'geometry_msgs/msg/Twist', TwistStamped: 'geometry_msgs/msg/TwistStamped'}


class PolledSubscription:
    """A raw subscription no executor dispatches: :meth:`take` takes its messages.

    The middleware keeps the newest ``depth`` messages, whatever the rate they arrive at; an
    executor would queue a callback per arrival, ahead of the timers, so a flood of one input
    could starve the control timer.

    rclpy (Jazzy) has no documented API to take a message outside an executor: its
    ``Subscription`` offers no ``take``, and its own ``wait_for_message`` and executors take
    through the implementation object (``Subscription.handle.take_message``), which is what
    this class creates and calls.
    """

    def __init__(self, node, msg_type, topic, qos):
        self.msg_type = msg_type
        check_is_valid_msg_type(msg_type)        # imports its type support
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                              qos.get_c_qos_profile())
        self.qos_profile = qos

    @property
    def topic_name(self):
        """The resolved topic name."""
        with self.handle:
            return self.handle.get_topic_name()

    def take(self):
        """The serialised message waiting longest (bytes), or None."""
        with self.handle:
            taken = self.handle.take_message(self.msg_type, True)
        return None if taken is None else taken[0]

    def destroy(self):
        """Destroy it (before its node)."""
        self.handle.destroy_when_not_in_use()


def _to_ns(time):
    """Nanoseconds of an ``rclpy.time.Time``, a ``builtin_interfaces/Time`` or an int."""
    if isinstance(time, Time):
        return time.nanoseconds
    if hasattr(time, 'sec'):
        return stamp_to_ns(time)
    return int(time)


class DuAxelControllerNode(Node):
    """The ``duaxel_controller`` node; keyword arguments go to ``rclpy.node.Node``.

    Raises :class:`~duaxel_control.parameters.ParameterError` (a ``ValueError`` listing every
    problem) when a parameter override is invalid; the caller reports it (``main`` prints it).

    For in-process runners: :meth:`step` runs one control step now (or at a given time);
    :attr:`last_result` is the library's ``StepResult`` of the latest step (``None`` when that
    step was a fault stop); :attr:`last_command` the command published; :attr:`commands_published`
    counts them; :meth:`latest_input_stamps` gives the header stamps of the inputs seen;
    :attr:`runtime` is the ROS-free :class:`~duaxel_control.controller_runtime.ControllerRuntime`
    that decides everything.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._values = declare_and_watch(self, CONTROLLER, self._on_parameters_changed,
                                             arguments=node_arguments(kwargs))
        except ParameterError:
            self.destroy_node()
            raise
        # Runs within the parameter change, before any step on the new clock.
        self.add_on_set_parameters_callback(self._on_clock_switch)
        settings = CONTROLLER.build(self._values)
        self.runtime = ControllerRuntime(settings, topics={
            name: self.resolve_topic_name(name) for name in ('joint_states', 'imu')})
        self._status_log = StatusLog()
        self._clock_watch = ClockWatch(CLOCK_WARN_AFTER)
        self._result_keys = ()
        self.commands_published = 0
        self.heading_offsets_published = 0
        self._status = (DiagnosticStatus.WARN, 'waiting for the first control step')
        self.last_step_duration = None    # wall s of the latest step() (publish included)
        self._step_duration_max = 0.0     # wall s, largest since the last /diagnostics

        self._command_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10)
        # The messages are kept: each step rewrites their data (they are serialised on publish).
        self._command_msg = Float64MultiArray()
        self._heading_offset_pub = self.create_publisher(Float64, HEADING_OFFSET_TOPIC, 10)
        self._heading_offset_msg = Float64()
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        node = settings.node
        self._odom = OdometryPublisher(self, node)
        self._twist_type = TwistStamped if node.use_stamped_vel else Twist
        # Depth 1 (keep the latest): only the newest sample of an input matters, and the
        # middleware keeps a buffer per queued sample the size of the largest message seen,
        # so a deeper queue lets a burst of huge messages hold depth x their size.
        # The inputs are taken, not dispatched: a flood of one cannot queue up in front of the
        # control timer (the middleware keeps the newest message, the node takes it every
        # INPUT_POLL_PERIOD wall seconds and at each step, a bounded number per poll).
        sensors = QoSProfile(depth=1, reliability=(
            ReliabilityPolicy.BEST_EFFORT if node.sensor_qos == 'best_effort'
            else ReliabilityPolicy.RELIABLE))
        # (subscription, on_bytes, takes, newest only), in the order of a poll.
        self._inputs = [
            (PolledSubscription(self, self._twist_type, 'cmd_vel', QoSProfile(depth=1)),
             self._raw_handler(self._twist_type, 'cmd_vel', self._on_twist),
             CMD_VEL_TAKES, True)]
        on_imu = self._raw_handler(Imu, 'imu', self._on_imu)
        on_joint_states = self._raw_handler(JointState, 'joint_states', self._on_joint_states)
        if node.control_trigger == 'joint_states':
            # Each joint_states runs a step as it arrives (the lowest latency): the sensors are
            # dispatched as they come, the step being the work per message by design of this
            # trigger (taken in the step, the IMU's reading would sit between the joint_states
            # and its command).
            self.create_subscription(Imu, 'imu', on_imu, sensors, raw=True)
            self.create_subscription(JointState, 'joint_states', on_joint_states, sensors,
                                     raw=True)
        else:
            self._inputs += [
                (PolledSubscription(self, Imu, 'imu', sensors), on_imu, SENSOR_TAKES, False),
                (PolledSubscription(self, JointState, 'joint_states', sensors),
                 on_joint_states, SENSOR_TAKES, False)]
        self._polling = False
        self._poll_timer = self.create_timer(INPUT_POLL_PERIOD, self.poll_inputs,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        rate = settings.control.control_rate
        if node.control_trigger == 'timer':
            self._control_timer = self.create_timer(1.0 / rate, self.step)
        self._diagnostics_timer = self.create_timer(1.0 / node.diagnostics_rate,
                                                    self.publish_diagnostics)
        self._terrain = TerrainPublisher(self, node)
        # The terrain goes out after the command of a step where it is due (not on a timer of
        # its own, which could fire before or after a step at the same clock time: what it
        # shows would then depend on which came first).
        self._terrain_period_ns = (round(NS_PER_S / node.terrain_publish_rate)
                                   if node.terrain_publish_rate > 0.0 else 0)
        self._terrain_due_ns = self._terrain_period_ns
        self._wall_timer = self.create_timer(WALL_CHECK_PERIOD, self.check_clock_and_graph,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'controlling at {rate:g} Hz ({node.control_trigger}), '
                               f'joints {list(self.runtime.layout.names)}')

    # --- the runtime's state, for in-process runners and tests -----------------------------
    @property
    def values(self):
        """The active parameter values, ``{name: value}`` (a copy)."""
        return dict(self._values)

    @property
    def controller(self):
        """The wrapped :class:`~duaxel_control.controller.DuAxelController`."""
        return self.runtime.controller

    @property
    def supervisor(self):
        """The :class:`~duaxel_control.supervisor.Supervisor` judging the inputs."""
        return self.runtime.supervisor

    @property
    def last_result(self):
        """The library's ``StepResult`` of the latest step (None after a stop)."""
        return self.runtime.last_result

    @property
    def last_command(self):
        """The latest command published, rad/s, ``[RL, RR, FL, FR]``."""
        return self.runtime.last_command

    @property
    def last_twist(self):
        """The limited twist of the latest step, ``(m/s, rad/s)``."""
        return self.runtime.last_twist

    @property
    def tilt_source(self):
        """What the latest body tilt came from (``TiltEstimate.source`` or 'imu')."""
        return self.runtime.tilt_source

    @property
    def odometry_state(self):
        """The latest ``OdometryState`` published on ``odom`` (None until the first)."""
        return self.runtime.odometry_state

    @property
    def steps(self):
        """Control steps run so far."""
        return self.runtime.steps

    def latest_input_stamps(self):
        """Header stamps (ns) of the latest ``joint_states``, ``imu`` and stamped ``cmd_vel``.

        Counted on receipt, usable or not, so a lockstep runner waiting for "the controller has
        seen the plant's data of time t" does not wait forever on a refused message. ``None``
        for an input not received yet (always for an unstamped ``cmd_vel``).
        """
        return self.runtime.input_stamps()

    def input_counts(self):
        """How many messages of each input arrived (usable, refused or dropped unread)."""
        return self.runtime.input_counts()

    # --- inputs -----------------------------------------------------------------------------
    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def poll_inputs(self):
        """Take the inputs waiting (the poll timer and each step call this).

        ``cmd_vel``: at most :data:`CMD_VEL_TAKES` messages, the newest one used; ``imu`` and
        ``joint_states``: at most :data:`SENSOR_TAKES` each, every one read in order. The
        work per call is bounded whatever the publishers' rate; at normal rates each message
        is taken within :data:`INPUT_POLL_PERIOD` of its arrival and read as it came. With
        ``control_trigger: joint_states`` the executor dispatches ``joint_states`` (each runs
        a step) and ``imu``; a call within a call does nothing.
        """
        if self._polling or not getattr(self, '_inputs', None):      # nested or destroyed
            return
        self._polling = True
        try:
            for subscription, on_bytes, takes, newest_only in self._inputs:
                data = None
                for _ in range(takes):
                    taken = subscription.take()
                    if taken is None:
                        break
                    if not newest_only:
                        on_bytes(taken)
                    data = taken
                if newest_only and data is not None:
                    on_bytes(data)
        finally:
            self._polling = False

    @property
    def polled_subscriptions(self):
        """The subscriptions the node takes from itself (not in ``subscriptions``)."""
        return tuple(entry[0] for entry in getattr(self, '_inputs', None) or ())

    def destroy_node(self):
        """Destroy the node, the polled subscriptions first (if made)."""
        for subscription in self.polled_subscriptions:
            subscription.destroy()
        self._inputs = None
        return super().destroy_node()

    def _raw_handler(self, msg_type, topic, handler):
        """``on_bytes(data)``: the size limit, deserialisation and ``handler(now_ns, msg)``.

        A message above ``max_message_size`` bytes is dropped unread; nothing escapes: a
        message that cannot even be deserialised is refused like any other unusable message.
        """
        limit = self.runtime.settings.node.max_message_size

        def on_bytes(data):
            now_ns = self._now_ns()
            if len(data) > limit:
                self._log_drop(self.runtime.drop(
                    topic, now_ns, f'{len(data)} bytes, above max_message_size {limit} bytes '
                    '(last good reading kept)'))
                return
            try:
                msg = deserialize_message(data, msg_type)
            except Exception as error:  # noqa: BLE001 - no message may kill the controller
                self._log_drop(self.runtime.drop(topic, now_ns, f'not a {msg_type.__name__} '
                                                 f'({type(error).__name__})'))
                return
            handler(now_ns, msg)
        return on_bytes

    def _log_drop(self, text):
        self.get_logger().warning(text, throttle_duration_sec=1.0)

    def _on_twist(self, now_ns, msg):
        stamped = isinstance(msg, TwistStamped)
        twist = msg.twist if stamped else msg
        warning = self.runtime.receive_twist(
            now_ns, twist.linear.x, twist.angular.z,
            stamp_to_ns(msg.header.stamp) if stamped else None)
        if warning:
            self.get_logger().warning(warning, throttle_duration_sec=1.0)

    def _on_joint_states(self, now_ns, msg):
        self._log_unusable(self.runtime.receive_joint_state(now_ns, msg))
        if self.runtime.settings.node.control_trigger == 'joint_states':
            self.step(now_ns)

    def _on_imu(self, now_ns, msg):
        self._log_unusable(self.runtime.receive_imu(now_ns, msg))

    def _log_unusable(self, text):
        if text:
            self.get_logger().error(text, throttle_duration_sec=1.0)

    # --- wall-clock checks ------------------------------------------------------------------
    def check_clock_and_graph(self, wall_s=None):
        """The wall timer's checks (``wall_s``: a wall time in s, monotonic if None).

        With ``use_sim_time``, a node clock that stood still for :data:`CLOCK_WARN_AFTER` wall
        seconds gives a WARN (logged and on ``/diagnostics``, whose own timer runs on the
        stopped clock), and so does more than one ``/clock`` publisher, named (the clock jumps
        between them); a ``cmd_vel`` publisher of the other type gives a WARN naming
        ``use_stamped_vel``; a ``joint_states`` or ``imu`` publisher whose QoS the subscription
        cannot match (:meth:`qos_mismatches`) is named in the status, instead of the generic
        hint while nothing arrives. Each is logged once by the status of the steps that show it
        (the status log), here only when no step will. Returns the warnings.
        """
        warnings, still = [], None
        if self.get_parameter('use_sim_time').value:
            wall_s = time.monotonic() if wall_s is None else wall_s
            still = self._clock_watch.check(self._now_ns(), wall_s)
            if still is not None:
                warnings.append(f'no /clock for {still:.0f} s: is the simulator running? '
                                '(use_sim_time is true)')
            clocks = self.get_publishers_info_by_topic('/clock')
            if len(clocks) > 1:
                names = ', '.join(sorted(f"{c.node_namespace.rstrip('/')}/{c.node_name}"
                                         for c in clocks))
                warnings.append(f'{len(clocks)} /clock publishers ({names}): the node clock '
                                'jumps between them — stop all but one')
        ours = _TYPE_NAMES[self._twist_type]
        for info in self.get_publishers_info_by_topic(self.resolve_topic_name('cmd_vel')):
            if info.topic_type != ours:
                wanted = 'true' if info.topic_type.endswith('TwistStamped') else 'false'
                warnings.append(
                    f'cmd_vel publisher {info.node_name} sends {info.topic_type}, this '
                    f'controller takes {ours}: set use_stamped_vel: {wanted}')
                break
        supervisor = self.runtime.supervisor
        supervisor.graph_warning = '; '.join(warnings) or None
        supervisor.input_hints = self.qos_mismatches()
        hints = list(supervisor.input_hints.values())
        stepping = still is None and self.runtime.last_step_ns is not None
        # A driving step's status carries the graph warnings, every step's the QoS hints.
        unshown = ([] if stepping and self.runtime.last_result is not None else warnings) + (
            [] if stepping else hints)
        for warning in unshown:
            self.get_logger().warning(warning, throttle_duration_sec=10.0)
        if unshown and not stepping:
            self._status = (DiagnosticStatus.WARN, '; '.join(warnings + hints))  # no step shows it
            self.publish_diagnostics()
        return warnings + hints

    def qos_mismatches(self):
        """``{input: text}`` for the ``joint_states``/``imu`` publishers the inputs cannot match.

        A RELIABLE subscription (``sensor_qos: reliable``) never receives from a BEST_EFFORT
        publisher (an IMU driver on the sensor-data QoS): the graph names it, and the text says
        which parameter to change. Durability, deadline and liveliness are the defaults on this
        side, which every publisher matches.
        """
        if self.runtime.settings.node.sensor_qos == 'best_effort':
            return {}
        hints = {}
        for name in ('joint_states', 'imu'):
            topic = self.resolve_topic_name(name)
            for info in self.get_publishers_info_by_topic(topic):
                if info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT:
                    publisher = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                    hints[name] = (f'{topic} publisher {publisher} offers BEST_EFFORT, this '
                                   'controller subscribes RELIABLE: set sensor_qos: best_effort')
                    break
        return hints

    # --- parameters -------------------------------------------------------------------------
    def _on_clock_switch(self, parameters):
        """``use_sim_time`` changed at run time: one zero command before the clock switches.

        The control timer runs on the node clock; on the new one it may not fire for a while
        (no ``/clock`` yet), and the command on the wire must not be the last driving one.
        The limiters restart from rest. Refuses nothing.
        """
        for parameter in parameters:
            if parameter.name != 'use_sim_time':
                continue
            if parameter.value != self.get_parameter('use_sim_time').value:
                self.publish_zero()
                self._set_status(WARN, f'use_sim_time switched to {parameter.value} at run '
                                 'time: zero command published; driving resumes on the new '
                                 'clock')
        return SetParametersResult(successful=True)

    def _on_parameters_changed(self, values, changed):
        """A validated run-time change: the runtime and the odom output take the new settings.

        All or nothing: a change that fails to apply (raises) puts the old settings back and
        is refused, so the node never runs on half of a set.
        """
        settings, old = CONTROLLER.build(values), self.runtime.settings
        try:
            self._configure(settings)
        except Exception as error:  # noqa: BLE001 - refused below, the old settings restored
            self._configure(old)
            raise ValueError(f'could not be applied ({type(error).__name__}: {error}): the '
                             'old values are kept') from error
        self._values = values

    def _configure(self, settings):
        self.runtime.configure(settings)
        self._odom.configure(settings.node)
        self._terrain.configure(settings.node)

    # --- the control step -------------------------------------------------------------------
    def step(self, now=None):
        """Run one control step at ``now`` (node clock if None; ``Time``, stamp or ns).

        Publishes one command and returns the library's ``StepResult`` (``None`` when the
        step stopped the wheels for a fault; the reason is in the diagnostics). Nothing
        escapes: an unexpected exception gives a zero command, an ERROR naming it and its
        traceback in the log. The wall duration goes to :attr:`last_step_duration`.
        """
        start = time.perf_counter()
        try:
            now_ns = self._now_ns() if now is None else _to_ns(now)
            self.poll_inputs()
            try:
                output = self.runtime.step(now_ns)
            except Exception as error:  # noqa: BLE001 - a crash here would stop the rover
                output = self.runtime.fail(error)
            self._publish(output)
        finally:
            self.last_step_duration = time.perf_counter() - start
            self._step_duration_max = max(self._step_duration_max, self.last_step_duration)
        # After the step's duration: the terrain's markers are for people, not the command.
        if self._terrain_period_ns and self._terrain_due(now_ns):
            self.publish_terrain()
        return output.result

    def _terrain_due(self, now_ns):
        """Whether the terrain goes out at the step at ``now_ns`` (and when it is due next).

        At the first step at or after each multiple of ``1 / terrain_publish_rate`` on the node
        clock; a clock sent back starts the count afresh.
        """
        period, due = self._terrain_period_ns, self._terrain_due_ns
        if now_ns < due - period:
            due = (now_ns // period + 1) * period
        if now_ns < due:
            self._terrain_due_ns = due
            return False
        self._terrain_due_ns = (now_ns // period + 1) * period
        return True

    def _publish(self, output):
        """Put one step's outputs on the wire: command, odom, heading offset; then the status."""
        msg = self._command_msg
        msg.data = output.command      # finite by the runtime's contract
        self._command_pub.publish(msg)
        self.commands_published += 1
        if output.odometry is not None:
            self._odom.publish(Time(nanoseconds=self.runtime.last_step_ns).to_msg(),
                               output.odometry)
        self._heading_offset_msg.data = output.heading_offset
        self._heading_offset_pub.publish(self._heading_offset_msg)
        self.heading_offsets_published += 1
        for level, text in output.log:
            self._log(level, text, throttle=1.0)
        self._set_status(output.level, output.message)

    def publish_terrain(self):
        """Publish the terrain model (a step where it is due calls this; nothing before a pose)."""
        state = self.runtime.odometry_state
        if state is not None:
            # Stamped with the step whose state it shows, as odom is.
            self._terrain.publish(Time(nanoseconds=self.runtime.last_step_ns).to_msg(),
                                  self.runtime.terrain, state)

    def _set_status(self, level, message):
        """Set the status; log it when its level or wording changes (throttled)."""
        self._status = (_LEVELS[level], message)
        line = self._status_log.update(level, message, time.monotonic())
        if line is not None:
            self._log(level, line[1])

    def _log(self, level, text, throttle=None):
        # One call site per severity and throttle (rclpy refuses a severity change at one call
        # site, and throttles per call site).
        logger = self.get_logger()
        if throttle is not None:
            if level == ERROR:
                logger.error(text, throttle_duration_sec=throttle)
            else:
                logger.warning(text, throttle_duration_sec=throttle)
        elif level == ERROR:
            logger.error(text)
        elif level == WARN:
            logger.warning(text)
        else:
            logger.info(text)

    def publish_zero(self):
        """Publish one zero command (shutdown path; the limiters are reset too)."""
        msg = self._command_msg
        msg.data = self.runtime.zero()
        self._command_pub.publish(msg)
        self.commands_published += 1

    def wait_for_commands_acked(self, timeout_sec=1.0):
        """Block until subscribers acknowledged the published commands (reliable QoS)."""
        return self._command_pub.wait_for_all_acked(Duration(seconds=timeout_sec))

    # --- diagnostics ------------------------------------------------------------------------
    @property
    def status(self):
        """``(level, message)`` of the latest step; level a ``DiagnosticStatus`` byte."""
        return self._status

    def diagnostic_status(self, now=None):
        """The ``DiagnosticStatus`` named :data:`STATUS_NAME` for time ``now`` (node clock).

        The message is short (at most 128 characters: the first reason and how many more);
        every reason is a ``reason_<k>`` value (continued in ``reason_<k>_2``, ...), and the
        step result's fields follow the library's ``StepResult`` (``n/a`` after a fault stop).
        """
        now_ns = self._now_ns() if now is None else _to_ns(now)
        level, message = self._status
        message, reasons = summary(message)
        pairs = reason_values(reasons)
        runtime_values = self.runtime.diagnostic_values(now_ns, self._result_keys)
        if self.runtime.last_result is not None:
            self._result_keys = tuple(result_values(self.runtime.last_result))
        pairs.update(runtime_values)
        pairs.update({
            'commands_published': self.commands_published,
            'step_duration': ('n/a' if self.last_step_duration is None
                              else self.last_step_duration),
            'step_duration_max': self._step_duration_max,
        })
        return DiagnosticStatus(
            level=level, name=STATUS_NAME, message=message, hardware_id='duaxel',
            values=[KeyValue(key=key, value=shown(value)) for key, value in pairs.items()])

    def publish_diagnostics(self):
        """Publish the status on ``/diagnostics`` (the diagnostics timer calls this)."""
        now = self.get_clock().now()
        msg = DiagnosticArray(status=[self.diagnostic_status(now)])
        msg.header.stamp = now.to_msg()
        self._diagnostics_pub.publish(msg)
        self._step_duration_max = 0.0


SUMMARY = ('The DuAxel roll-compensated passive-steering controller: turns a body twist on '
           'cmd_vel into four wheel speeds, steering the two passive Axels through the wheels '
           "and compensating the front Axel's roll (steer targets and wheel speed scaling), and "
           "estimates the rover's 3D pose on odom. SIGINT/SIGTERM publish one zero wheel command "
           'first.')


def usage():
    """The ``--help`` text: what the node does, its topics and every parameter."""
    config = shipped_or_share_path('config', 'duaxel_controller.yaml')
    return node_usage(NODE_NAME, SUMMARY, CONTROLLER_TOPICS, CONTROLLER, examples=(
        f'{NODE_NAME} --ros-args -p kp:=0.2 -p use_sim_time:=true',
        f'{NODE_NAME} --ros-args --params-file {config}'))


def main(args=None):
    """Entry point of ``ros2 run duaxel_control duaxel_controller``; returns the exit code.

    ``-h``/``--help`` prints :func:`usage` and returns 0 without starting ROS. SIGINT and
    SIGTERM end the spin; one zero command is published (and acknowledged, up to 1.1 s) before
    the node is destroyed, and the exit code is 0. Everything after the stop request runs
    under a :class:`~duaxel_control.node_exit.TeardownWatchdog`, so the process is gone within
    2 s of the signal even if DDS teardown stalls (then exit code 1, logged). Invalid
    parameters: the reasons on stderr and exit code 1.
    """
    argv = sys.argv if args is None else args
    if wants_help(argv):
        print(usage(), end='')
        return 0

    def start():
        node = DuAxelControllerNode()
        # The events executor does the same work with far less Python per callback: it is
        # what sustains high control rates on one core (benchmarks/bench_controller.py).
        executor = EventsExecutor()
        executor.add_node(node)
        return node, lambda timeout: executor.spin_once(timeout_sec=timeout)

    def final_zero(node, timeout):
        node.publish_zero()
        node.wait_for_commands_acked(timeout)

    return run_until_stopped(NODE_NAME, start, final_zero=final_zero, refusals=ParameterError,
                             args=args)


if __name__ == '__main__':
    sys.exit(main())
