"""Controller and plant nodes on one executor, in lockstep on simulated time (launch-free).

:class:`ClosedLoop` wires ``duaxel_sim`` (lockstep mode), ``duaxel_controller``
(``use_sim_time``), a teleop node that publishes the scenario's twist on ``cmd_vel`` the way
``ros2 topic pub`` would and records every topic the nodes publish (serialised, with the
publisher's QoS, as ``ros2 bag record`` would: see :attr:`ClosedLoop.on_message`), all on one
executor in a private ``rclpy.Context``. Everything crosses real ROS topics; only the order of
events is fixed, so a run is deterministic. One control period ``k`` is:

1. the physics advances to ``t_k`` with the last wheel command;
2. teleop publishes ``cmd_vel``; the plant publishes ``joint_states``/``imu``/``odom`` stamped
   ``t_k`` (but a topic a scenario's sensor dropout holds back); spin until the controller has
   seen them;
3. the plant publishes ``/clock = t_k``; the controller's timer fires; spin until the plant has
   received that step's wheel command (the caller then records the period).

With a path follower (the ``follow-*`` modes, ``follower=`` values), ``duaxel_path_follower``
(``use_sim_time``, its rate timer cancelled) joins the executor: the teleop node publishes the
scenario's waypoints once on ``plan`` (``nav_msgs/Path`` in ``odom``), and in a following period
step 2's ``cmd_vel`` is the follower's :meth:`~PathFollowerNode.step` instead of the teleop's
twist, in the periods where its rate timer would have fired (``rate`` on its clock, 20 Hz by
default: the controller holds the latest twist in between, as on the rover). Each period ends
only once the follower has received the controller's ``odom`` and ``heading_offset`` of that
period and its ``/clock``, so its next step decides on the estimate of the latest period (the
controller's odometry, never the plant's ground truth).

The waits have wall-clock guards (a stuck loop raises instead of hanging) but no sleeps: time only
moves when the plant steps. One plant per loop: a restarted plant would send the clock back, and
rcl re-phases the control timer at such a jump, so this runner's one-step-per-period check would
fail (``test_reliability_faults.py`` drives restarts with a loop of its own).
"""

import io
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Path
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState

from duaxel_control.controller_node import DuAxelControllerNode
from duaxel_control.interface import COMMAND_TOPIC, HEADING_OFFSET_TOPIC
from duaxel_control.parameters import flatten_parameters
from duaxel_control.path_follower_node import PathFollowerNode
from duaxel_control.ros_conversions import stamp_to_ns
from duaxel_control.sim.lockstep import period_steps, RateTimer
from duaxel_control.sim.modes import control_rate_of
from duaxel_control.sim.record_row import sample_row
from duaxel_control.sim.sim_node import DuAxelSimNode


class LoopStalled(RuntimeError):
    """A node did not answer within the wall-clock guard; the message says which."""


#: Topics never recorded: the parameter event stream says nothing about the run.
_NOT_RECORDED = ('/parameter_events',)


class ClosedLoop:
    """One closed-loop run of a scenario; use as a context manager or call :meth:`close`.

    Args:
        scenario_path: scenario YAML (``config/scenarios/*.yaml``).
        controller: the controller's parameter values as
            :func:`~duaxel_control.sim.modes.controller_values` merges them (file, scenario,
            mode); the loop only adds ``use_sim_time``.
        physics_rate: plant steps per second (Hz). seed: plant noise seed.
        stall_timeout: wall seconds a single wait may take before :class:`LoopStalled`.
        record: keep every ``joint_states``/``imu``/``odom``/``/diagnostics`` message (off for
            benchmarks).
        follower: the path follower's parameter values
            (:func:`~duaxel_control.sim.modes.follower_values`) to drive the scenario's
            waypoints with ``duaxel_path_follower``; ``None`` = teleop only.
        context: an initialised ``rclpy.Context`` to build the nodes in; the loop creates and
            destroys only its own nodes, never inits or shuts the context down (a caller running
            many loops keeps one DDS participant). Default: a private context, shut down by
            :meth:`close`.
    """

    def __init__(self, scenario_path, controller, *, physics_rate=240.0, seed=0,
                 stall_timeout=10.0, record=True, context=None, follower=None):
        self.stall_timeout = stall_timeout
        self.record = record
        self._own_context = context is None
        self.context = rclpy.Context() if context is None else context
        if self._own_context:
            rclpy.init(context=self.context)
        self._nodes = []
        try:
            self._build(scenario_path, controller, physics_rate, seed, follower)
        except BaseException:
            self.close()
            raise

    def _build(self, scenario_path, controller, physics_rate, seed, follower):
        ctx = self.context
        # No parameter or type-description services: nothing calls them in-process, and each
        # is an entity the executor would wait on at every spin.
        quiet = dict(context=ctx, start_parameter_services=False)
        no_type_service = [Parameter('start_type_description_service', value=False)]
        self.sim = self._add(DuAxelSimNode(**quiet, parameter_overrides=no_type_service + [
            Parameter('scenario', value=str(scenario_path)), Parameter('lockstep', value=True),
            Parameter('physics_rate', value=float(physics_rate)), Parameter('seed', value=seed),
        ]))
        self.scenario = self.sim.scenario
        # The values arrive merged (controller_values); only the clock source is the loop's.
        values = flatten_parameters(controller)
        self.control_rate = control_rate_of(values)
        values['use_sim_time'] = True
        self.controller = self._add(DuAxelControllerNode(
            **quiet, parameter_overrides=no_type_service + [
                Parameter(name, value=value) for name, value in values.items()]))
        # One node plays teleop (cmd_vel, as `ros2 topic pub` would) and recorder.
        self.teleop = self._add(rclpy.create_node('duaxel_experiment', **quiet,
                                                  parameter_overrides=no_type_service))
        self._cmd_pub = self.teleop.create_publisher(Twist, 'cmd_vel', 10)
        #: ``duaxel_path_follower`` in the follow modes, else ``None``.
        self.follower = None
        if follower is not None:
            self._build_follower(follower, quiet, no_type_service)
        self.diagnostics, self.joint_states, self.imu = [], {}, {}
        #: The controller's ``odom`` messages, ``{stamp_ns: message}`` (when recording).
        self.odom = {}
        #: Recorded topics, ``{resolved name: message class}``, and messages received of each.
        self.recorded_topics, self.message_counts = {}, {}
        self._on_message = None
        # Messages recorded before anyone listens (the plan, sent while the loop is built):
        # kept for the first on_message, so a bag has them too.
        self._early_messages = []
        if self.record:
            self._record_every_topic()
        self.executor = events_executor(ctx)
        for node in self._nodes:
            self.executor.add_node(node)
        self.physics_rate = float(physics_rate)
        self._period = 0
        self._wait_for_discovery()
        if self.follower is not None:
            self._send_plan()

    def _build_follower(self, values, quiet, no_type_service):
        shared = flatten_parameters(values)
        shared['use_sim_time'] = True
        self.follower = self._add(PathFollowerNode(**quiet, parameter_overrides=no_type_service + [
            Parameter(name, value=value) for name, value in shared.items()]))
        # The loop calls step() where the timer would fire, in its order; no timer may publish
        # between. rcl's timer fires first one period after it starts (simulated time 0), then
        # at each multiple of the period the clock reaches (missed ones skipped).
        self.follower.step_timer.cancel()
        self._follower_timer = RateTimer(self.follower.get_parameter('rate').value)
        self._plan_pub = self.teleop.create_publisher(Path, 'plan', 10)

    def _send_plan(self):
        """Publish the scenario's waypoints (in ``odom``) on ``plan``; wait for the follower."""
        msg = Path()
        msg.header.frame_id = self.follower.get_parameter('odom_frame_id').value
        for x, y in self.scenario.waypoints_in_odom():
            pose = PoseStamped()
            pose.header.frame_id = msg.header.frame_id
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        before = self.follower.plans_received
        recorded = self._received(self._plan_pub.topic_name)
        self._plan_pub.publish(msg)
        self._spin_until(lambda: self.follower.plans_received > before, 'the follower on plan')
        if self.record:
            self._spin_until(lambda: self._received(self._plan_pub.topic_name) > recorded,
                             'the recorder on plan')
        if self.follower.follower.path is None:
            reason = self.follower.follower.step((0.0, 0.0, 0.0), 0.0).message
            raise ValueError(f'{self.scenario.name}: the path follower refused the scenario '
                             f'path: {reason}')

    def _add(self, node):
        self._nodes.append(node)
        return node

    def _record_every_topic(self):
        """Subscribe (raw CDR, the publisher's QoS) to every topic the three nodes publish."""
        keep = {JointState: self._keep_joints, Imu: self._keep_imu,
                DiagnosticArray: self.diagnostics.append}
        publishers = {}
        for node in self._nodes:
            for publisher in node.publishers:
                if publisher.topic_name not in _NOT_RECORDED:
                    publishers.setdefault(publisher.topic_name, publisher)
        self._recorded_publishers = list(publishers.values())
        for topic, publisher in sorted(publishers.items()):
            msg_type = publisher.msg_type
            self.recorded_topics[topic] = msg_type
            self.message_counts[topic] = 0
            # The controller's estimate (not the plant's ground_truth/odom, also an Odometry).
            keeper = self._keep_odom if topic == '/odom' else keep.get(msg_type)
            self.teleop.create_subscription(
                msg_type, topic, self._recorder(topic, msg_type, keeper),
                publisher.qos_profile, raw=True)

    @property
    def on_message(self):
        """Called as ``on_message(topic, receive_time_ns, cdr_bytes)`` for every recorded message.

        The receive time is on the simulated clock; e.g. a bag writer. ``None`` = nobody. The
        first callable set is handed the messages recorded before it (the ``plan`` a loop with
        a follower sends while it is built), so it sees every message ``message_counts``
        counts; later, messages that arrive while it is ``None`` are counted, not kept.
        """
        return self._on_message

    @on_message.setter
    def on_message(self, callback):
        self._on_message = callback
        if callback is not None and self._early_messages is not None:
            early, self._early_messages = self._early_messages, None
            for message in early:
                callback(*message)

    def _recorder(self, topic, msg_type, keep):
        def on_raw(data):
            self.message_counts[topic] += 1
            if keep is not None:
                keep(deserialize_message(data, msg_type))
            if self._on_message is not None:
                self._on_message(topic, self.sim.sim_time_ns(), data)
            elif self._early_messages is not None:
                self._early_messages.append((topic, self.sim.sim_time_ns(), data))
        return on_raw

    def _keep_joints(self, msg):
        self.joint_states[stamp_to_ns(msg.header.stamp)] = msg

    def _keep_imu(self, msg):
        self.imu[stamp_to_ns(msg.header.stamp)] = msg

    def _keep_odom(self, msg):
        self.odom[stamp_to_ns(msg.header.stamp)] = msg

    def _received(self, topic):
        """Messages the recorder has received on ``topic`` (0 when not recording)."""
        return self.message_counts.get(topic, 0)

    def _spin_until(self, done, what, poll=None):
        """Spin until ``done()``; with ``poll``, call it between spins that do not wait.

        ``poll`` takes messages the executor does not see (a node's own polled
        subscriptions), so their arrival wakes nobody: the loop spins without blocking and
        polls until they are in.
        """
        deadline = time.monotonic() + self.stall_timeout
        timeout = 0.05 if poll is None else 0.0
        while True:
            if poll is not None:
                poll()
            if done():
                return
            if time.monotonic() > deadline:
                raise LoopStalled(f'closed loop stalled waiting for {what} '
                                  f'(control period {self._period})')
            self.executor.spin_once(timeout_sec=timeout)

    def _wait_for_discovery(self):
        ctl, sim = self.controller, self.sim
        checks = [
            (lambda: self._cmd_pub.get_subscription_count() >= 1, 'cmd_vel subscriber'),
            (lambda: sim.count_subscribers('joint_states') >= 1, 'joint_states subscriber'),
            (lambda: sim.count_subscribers('imu') >= 1, 'imu subscriber'),
            (lambda: sim.count_subscribers('/clock') >= 1, 'the controller on /clock'),
            (lambda: ctl.count_subscribers(COMMAND_TOPIC) >= 1,
             'the plant on the wheel commands'),
        ]
        follower = self.follower
        if follower is not None:
            checks += [
                (lambda: sim.count_subscribers('/clock') >= 2, 'the follower on /clock'),
                (lambda: _publisher(ctl, '/odom').get_subscription_count() >= 1 + self.record,
                 'the follower on odom'),
                (lambda: _publisher(follower, '/cmd_vel').get_subscription_count()
                 >= 1 + self.record, "the controller on the follower's cmd_vel"),
                (lambda: _publisher(ctl, '/' + HEADING_OFFSET_TOPIC).get_subscription_count()
                 >= 1 + self.record, 'the follower on heading_offset'),
                (lambda: self._plan_pub.get_subscription_count() >= 1, 'the follower on plan'),
            ]
        if self.record:
            # The recorder on every recorded topic, on top of the nodes' own readers.
            for publisher in self._recorded_publishers:
                topic = publisher.topic_name
                readers = 1 + sum(any(sub.topic_name == topic for sub in (
                    *node.subscriptions, *getattr(node, 'polled_subscriptions', ())))
                    for node in self._nodes if node is not self.teleop)
                checks.append((lambda pub=publisher, n=readers: pub.get_subscription_count() >= n,
                               f'the recorder on {publisher.topic_name}'))
        for done, what in checks:
            self._spin_until(done, what)

    @property
    def steps_per_period(self):
        """Physics steps from this period to the next (:func:`.lockstep.period_steps`)."""
        return period_steps(self._period, self.physics_rate, self.control_rate)

    def run_period(self, linear=0.0, angular=0.0, *, follow=False):
        """Advance one control period with the twist ``(linear m/s, angular rad/s)`` commanded.

        ``follow=True`` (a loop with a follower): the follower's :meth:`step` publishes
        ``cmd_vel`` instead, decided on the controller's ``odom`` of the period before, if its
        rate timer is due on its clock (the previous period's time); otherwise no ``cmd_vel``
        is sent and the controller keeps the follower's last one.
        Returns the period's time stamp (ns of simulated time). When recording, the period ends
        once the recorder has also received this period's ``cmd_vel`` (if one was sent),
        ``joint_states``, ``imu``, ``/clock``, wheel command and ``odom``; with a follower,
        once the follower has received that ``odom`` and ``/clock``.
        """
        if follow and self.follower is None:
            raise ValueError('run_period(follow=True) needs a loop built with follower=')
        sim, ctl, record = self.sim, self.controller, self.record
        sim.advance(self.steps_per_period)
        self._period += 1
        stamp = sim.sim_time_ns()
        before = ctl.input_counts()['cmd_vel']
        if record:
            cmd_topic, command_topic = self._cmd_pub.topic_name, self._command_topic
            recorded = {topic: self._received(topic)
                        for topic in (cmd_topic, '/clock', command_topic)}
        twist_sent = True
        if follow:
            twist_sent = self._follower_timer.due(self.follower.get_clock().now().nanoseconds)
            if twist_sent:
                self.follower.step()
        else:
            twist = Twist()
            twist.linear.x, twist.angular.z = float(linear), float(angular)
            self._cmd_pub.publish(twist)
        # A scenario's sensor dropout keeps a topic back: wait only for what was published.
        sensors = sim.publish_sensors()
        joints_sent, imu_sent = 'joint_states' in sensors, 'imu' in sensors

        def inputs_seen():
            stamps = ctl.latest_input_stamps()
            return ((not joints_sent or stamps['joint_states'] == stamp)
                    and (not imu_sent or stamps['imu'] == stamp)
                    and (not twist_sent or ctl.input_counts()['cmd_vel'] > before))
        # The controller takes its inputs on a wall-clock poll timer (every 2 ms); the loop
        # takes them as that timer would, as soon as they arrive, instead of waiting for it.
        self._spin_until(inputs_seen, 'the controller to receive cmd_vel, joint_states and imu',
                         poll=ctl.poll_inputs)
        if record:
            self._spin_until(lambda: ((not joints_sent or stamp in self.joint_states)
                                      and (not imu_sent or stamp in self.imu)
                                      and (not twist_sent or self._received(cmd_topic)
                                           > recorded[cmd_topic])),
                             'the recorder to receive cmd_vel, joint_states and imu')
        received = sim.commands_received + sim.commands_rejected
        steps = ctl.steps
        odom_before = ctl.odometry_state    # replaced when the step publishes odom
        offsets = ctl.heading_offsets_published
        offsets_seen = self.follower.heading_offsets_received if self.follower else 0
        sim.publish_clock()
        self._spin_until(lambda: (sim.commands_received + sim.commands_rejected > received
                                  and (not record or (
                                      self._received('/clock') > recorded['/clock']
                                      and self._received(command_topic)
                                      > recorded[command_topic]))),
                         'the wheel command of this control step')
        if ctl.steps != steps + 1:
            raise LoopStalled(f'expected one control step per period, got {ctl.steps - steps}')
        published = ctl.odometry_state is not odom_before
        follower = self.follower
        if published and (record or follower is not None):
            self._spin_until(lambda: ((not record or stamp in self.odom) and (
                follower is None or (follower.latest_odom_stamp_ns == stamp
                                     and follower.get_clock().now().nanoseconds >= stamp))),
                             'the odom of this control step')
        elif follower is not None:
            self._spin_until(lambda: follower.get_clock().now().nanoseconds >= stamp,
                             'the follower on /clock')
        if follower is not None:
            # The follower's next step aims along the heading this step steered to.
            expected = offsets_seen + ctl.heading_offsets_published - offsets
            self._spin_until(lambda: follower.heading_offsets_received >= expected,
                             'the heading_offset of this control step')
        return stamp

    @property
    def _command_topic(self):
        return '/' + COMMAND_TOPIC.lstrip('/')

    def flush(self, spins=5):
        """Deliver messages still in flight to the recorder (e.g. the last ``/diagnostics``)."""
        for _ in range(spins):
            self.executor.spin_once(timeout_sec=0.01)

    def sample(self, stamp):
        """Ground truth and controller state now, a dict of floats (:mod:`.record_row`)."""
        return sample_row(stamp, self.sim.plant, self.scenario, self.controller.last_result,
                          self.controller.last_command)

    def close(self):
        """Destroy the nodes and, if the loop made it, shut its context down (idempotent)."""
        executor = getattr(self, 'executor', None)
        if executor is not None:
            # Stop the executor before the nodes go: while it runs it keeps their endpoints
            # alive, and the graph would go on showing them to the next loop for seconds.
            executor.shutdown()
            self.executor = None
        for node in reversed(self._nodes):
            node.destroy_node()
        self._nodes = []
        if self._own_context:
            rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        """Run inside a ``with`` block; :meth:`close` on exit."""
        return self

    def __exit__(self, *exc):
        """Close the loop."""
        self.close()


def _publisher(node, topic):
    """The publisher of ``node`` on the resolved ``topic`` (``/odom``)."""
    return next(p for p in node.publishers if p.topic_name == topic)


def events_executor(context):
    """rclpy's EventsExecutor, for far less Python work per spin than SingleThreadedExecutor.

    It enables ``faulthandler`` on ``sys.stderr``, which needs a real file descriptor, so a
    captured stderr (pytest, notebooks) is swapped out meanwhile.
    """
    stderr = sys.stderr
    try:
        stderr.fileno()
    except (AttributeError, ValueError, io.UnsupportedOperation):
        sys.stderr = sys.__stderr__
    try:
        return EventsExecutor(context=context)
    finally:
        sys.stderr = stderr


