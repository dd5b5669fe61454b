"""A headless pybullet plant of the DuAxel rover: the physics stand-in for a Gazebo diff-drive.

:class:`DuAxelPlant` owns one pybullet client (``DIRECT`` unless ``gui``), so several plants can
live in one process. It builds the scenario's world (``world.py``: the ground, the obstacles,
``urdf/duaxel.urdf`` at the start pose), steps the physics at a fixed rate and reads the state
and the sensors. No ROS here: the node ``sim_node.py`` wraps it.

Conventions (``docs/conventions.md``): REP-103 world frame (x forward, y left, z up), SI units,
quaternions ``[x, y, z, w]``. Wheel commands are joint velocities in rad/s in the order
``[rear_left, rear_right, front_left, front_right]``; positive drives the rover forward. The
steering joints and the front roll joint are passive (motor off, small viscous damping); the
wheels are velocity-controlled motors with a torque limit, like ros2_control's velocity interface.

Sensors: :meth:`DuAxelPlant.imu` and :meth:`DuAxelPlant.measured_joint_state` are what a rover's
IMU and encoders would report, with the scenario's :class:`~.sensor_profiles.Sensors` model (white
noise, Gauss-Markov biases, encoder quantisation; see
:class:`~.sensor_model.SensorModel`), seeded by ``seed``; :meth:`~DuAxelPlant.joint_state`,
:meth:`~DuAxelPlant.base_pose` and :meth:`~DuAxelPlant.roll_pitch_yaw` are ground truth
(``plant_readings.py``).

Faults: the scenario's ``faults:`` (:class:`~.faults.FaultSchedule`, :attr:`DuAxelPlant.faults`)
on the plant's clock. A push is an external force and torque on the base at its centre of mass,
world frame, applied before every physics step of its window (pybullet clears external forces
after each step); the gyro events act in the sensor model; the dropouts in ``duaxel_sim``.
"""

import math

import numpy as np

from duaxel_control.rotations import quaternion_matrix, rotation_between
from duaxel_control.sim.bullet import p
from duaxel_control.sim.faults import FaultSchedule
from duaxel_control.sim.plant_readings import BasePose, ImuReading, WheelContact
from duaxel_control.sim.sensor_model import JOINT_NAMES, SensorModel, WHEEL_JOINTS
from duaxel_control.sim.urdf_geometry import urdf_geometry
from duaxel_control.sim.world import build_terrain, spawn_rover

GRAVITY = 9.81  # m/s^2
_GRAVITY_WORLD = np.array([0.0, 0.0, -GRAVITY])


class DuAxelPlant:
    """The DuAxel rover in a pybullet world built from a scenario (see :mod:`.scenario`).

    Bit-for-bit deterministic for the same scenario, ``seed`` and command sequence (the sensor
    noise streams derive from ``seed``, see :class:`~.sensor_model.SensorModel`; the physics has
    no noise).
    """

    def __init__(self, scenario, *, physics_rate=240.0, seed=0, gui=False,
                 wheel_torque_limit=30.0, joint_damping=0.5, sensors=None,
                 settle_time=0.5, urdf=None):
        """Connect a pybullet client, build the world, spawn the rover and let it settle.

        ``physics_rate`` (Hz) sets the fixed time step; ``wheel_torque_limit`` (N m) is each
        wheel motor's maximum torque; ``joint_damping`` (N m s/rad) is the viscous damping of the
        passive steer and roll joints; ``sensors`` (a :class:`~.sensor_profiles.Sensors`,
        default the scenario's) the sensor model; ``settle_time`` (s) of zero wheel commands
        after spawning (the clock restarts at 0 afterwards).
        """
        for name, value in (('physics_rate', physics_rate), ('wheel_torque_limit',
                                                             wheel_torque_limit)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name}: must be a positive number, got {value!r}')
        if not (math.isfinite(joint_damping) and joint_damping >= 0):
            raise ValueError(f'joint_damping: must be a number >= 0, got {joint_damping!r}')
        self.scenario = scenario
        self.gui = bool(gui)
        self.physics_rate = float(physics_rate)
        self.dt = 1.0 / self.physics_rate
        self.wheel_torque_limit = float(wheel_torque_limit)
        self.joint_damping = float(joint_damping)
        self.geometry = urdf_geometry(urdf)
        self.seed = seed
        #: The scenario's events (:class:`~.faults.FaultSchedule`), on :attr:`time`.
        self.faults = FaultSchedule(scenario.faults)
        self.sensor_model = SensorModel(scenario.sensors if sensors is None else sensors, seed,
                                        faults=self.faults)
        self._steps = 0
        self._pushes = False          # no push while the rover settles
        self._commands = np.zeros(4)

        self._cid = p.connect(p.GUI if gui else p.DIRECT)
        if self._cid < 0:
            raise RuntimeError('pybullet: could not connect a physics client')
        cid = self._cid
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0,
                                    deterministicOverlappingPairs=1, physicsClientId=cid)
        self._build_world(urdf)
        self.step(round(settle_time * self.physics_rate))
        self._steps = 0
        self._pushes = self.faults.has_pushes
        # The IMU reports means since its previous sample: the acceleration (velocity change)
        # and the body rate (rotation, a delta-angle output).
        pose = self.base_pose()
        self._imu_velocity = pose.linear_velocity
        self._imu_orientation = pose.orientation_xyzw
        self._imu_steps = 0
        self._imu_acceleration = np.zeros(3)      # at rest after settling
        self._imu_rate = quaternion_matrix(pose.orientation_xyzw).T @ pose.angular_velocity

    # ------------------------------------------------------------------------------------------
    # the world

    def _build_world(self, urdf):
        cid = self._cid
        terrain = build_terrain(cid, self.scenario, self.geometry.wheel_separation, self.gui)
        #: The ground and the obstacles (:class:`~.world.Terrain`).
        self.terrain = terrain
        #: The ground's bodies (the plane, or the slabs around a heightfield), the first one.
        self.ground_ids, self.ground_id = terrain.ground_ids, terrain.ground_ids[0]
        #: The obstacles' bodies, the heightfield's last.
        self.obstacle_ids = terrain.obstacle_ids
        #: ``(xs, ys, heights)`` of the rough ground, or ``None``; its body id.
        self.heightfield, self.heightfield_id = terrain.heightfield, terrain.heightfield_id
        rover = spawn_rover(cid, self.scenario.start, self.geometry, terrain, self.joint_damping,
                            urdf)
        self.robot_id = rover.robot_id
        self._joints, self._wheels = rover.joints, rover.wheels
        self._apply_wheel_commands()

    def terrain_height(self, x, y):
        """The nominal ground height (m) at world (x, y): the heightfield's, else 0.

        Obstacles other than the heightfield are not included (use a ray test for those).
        """
        return self.terrain.height(x, y)

    # ------------------------------------------------------------------------------------------
    # commands and stepping

    @property
    def client_id(self):
        """The pybullet physics client id (for ray tests and debugging; pass it everywhere)."""
        return self._cid

    @property
    def joint_names(self):
        """The seven joint names, in the order :meth:`joint_state` reports them."""
        return list(JOINT_NAMES)

    @property
    def wheel_names(self):
        """The four wheel joint names, in command order."""
        return list(WHEEL_JOINTS)

    @property
    def time(self):
        """Simulated time since the end of settling (s): steps / physics_rate."""
        return self._steps * self.dt

    @property
    def steps(self):
        """Physics steps taken since the end of settling."""
        return self._steps

    @property
    def wheel_commands(self):
        """The wheel velocity targets in force (rad/s, command order), a copy."""
        return self._commands.copy()

    def set_wheel_commands(self, speeds):
        """Set the four wheel velocity targets; they hold until the next call.

        ``speeds``: rad/s, ``[rear_left, rear_right, front_left, front_right]``.

        Raises ``ValueError`` on a wrong length or a non-finite value (the targets are unchanged).
        """
        try:
            values = np.asarray(speeds, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f'wheel commands: expected 4 numbers (rad/s, [rear_left, '
                             f'rear_right, front_left, front_right]), got {speeds!r}') from None
        if values.shape != (4,):
            raise ValueError(f'wheel commands: expected 4 values (rad/s, [rear_left, rear_right, '
                             f'front_left, front_right]), got {values.size}')
        if not np.isfinite(values).all():
            raise ValueError(f'wheel commands: every value must be finite, got {values.tolist()}')
        self._commands = values.copy()
        self._apply_wheel_commands()

    def _apply_wheel_commands(self):
        n = len(self._wheels)
        p.setJointMotorControlArray(self.robot_id, self._wheels, p.VELOCITY_CONTROL,
                                    targetVelocities=self._commands.tolist(),
                                    forces=[self.wheel_torque_limit] * n,
                                    physicsClientId=self._cid)

    def step(self, n=1):
        """Advance the physics by ``n`` fixed steps of ``1 / physics_rate`` s.

        A step that starts while a scenario push acts (:meth:`.faults.FaultSchedule.push`)
        has its force and torque on the base.
        """
        cid = self._cid
        n = int(n)
        if self._pushes:
            for _ in range(n):
                self._apply_push()
                p.stepSimulation(physicsClientId=cid)
                self._steps += 1
            return
        for _ in range(n):
            p.stepSimulation(physicsClientId=cid)
        self._steps += max(n, 0)

    def _apply_push(self):
        """The pushes acting now, as one external force and torque on the base (world frame)."""
        wrench = self.faults.push(self.time)
        if wrench is None:
            return
        force, torque = wrench
        cid = self._cid
        # The base's position is its centre of mass (pybullet's base frame is its inertial one).
        position, _ = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=cid)
        p.applyExternalForce(self.robot_id, -1, force, position, p.WORLD_FRAME,
                             physicsClientId=cid)
        p.applyExternalTorque(self.robot_id, -1, torque, p.WORLD_FRAME, physicsClientId=cid)

    # ------------------------------------------------------------------------------------------
    # state and sensors

    @property
    def sensors(self):
        """The :class:`~.sensor_profiles.Sensors` in force; assign to change them at run time."""
        return self.sensor_model.sensors

    @sensors.setter
    def sensors(self, sensors):
        self.sensor_model.sensors = sensors

    def measured_joint_state(self):
        """What the encoders report: ``(names, positions, velocities)`` with the sensor model.

        Steer/roll positions quantised, wheel positions quantised, wheel speeds with noise
        (:meth:`.sensor_model.SensorModel.joints`); exactly :meth:`joint_state` with the
        ``ideal`` profile.
        """
        names, positions, velocities = self.joint_state()
        positions, velocities = self.sensor_model.joints(names, positions, velocities)
        return names, positions, velocities

    def joint_state(self):
        """Return the ground-truth ``(names, positions, velocities)`` of all seven joints."""
        states = p.getJointStates(self.robot_id, self._joints, physicsClientId=self._cid)
        positions = np.array([s[0] for s in states])
        velocities = np.array([s[1] for s in states])
        return list(JOINT_NAMES), positions, velocities

    def joint_positions(self):
        """Return ``{joint name: position}`` (rad) for all seven joints."""
        names, positions, _ = self.joint_state()
        return dict(zip(names, positions.tolist()))

    def base_pose(self):
        """Return the ground-truth :class:`BasePose` of base_link (world frame)."""
        cid = self._cid
        position, orientation = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=cid)
        linear, angular = p.getBaseVelocity(self.robot_id, physicsClientId=cid)
        return BasePose(np.array(position), np.array(orientation), np.array(linear),
                        np.array(angular))

    def imu(self, pose=None):
        """Return the measured :class:`ImuReading` at the base_link origin (sensor model on).

        The true rates are the means since the previous call, as an IMU's decimation filter
        or delta-angle/delta-velocity output gives them (one physics step's values would alias
        the contact solver's impulses): the body rate is the rotation from the previous
        sample's orientation to this one's (body frame) over the time between, the linear
        acceleration the base velocity's change over that time, minus gravity, rotated into
        the body frame: ``R_WB^T (a - g)``. The errors of :class:`~.sensor_model.SensorModel`
        are added (none with the ``ideal`` profile), and the scenario's gyro faults. A second
        call at the same step repeats the means. ``pose``: this step's :meth:`base_pose`, if
        the caller has it already (queried otherwise).
        """
        if pose is None:
            pose = self.base_pose()
        rotation = quaternion_matrix(pose.orientation_xyzw)
        elapsed = (self._steps - self._imu_steps) * self.dt
        if elapsed > 0.0:
            self._imu_acceleration = (pose.linear_velocity - self._imu_velocity) / elapsed
            self._imu_rate = rotation_between(self._imu_orientation,
                                              pose.orientation_xyzw) / elapsed
            self._imu_velocity = pose.linear_velocity
            self._imu_orientation = pose.orientation_xyzw
            self._imu_steps = self._steps
        angular = self._imu_rate
        specific_force = rotation.T @ (self._imu_acceleration - _GRAVITY_WORLD)
        orientation, angular, specific_force = self.sensor_model.imu(
            self.time, pose.orientation_xyzw, angular, specific_force)
        return ImuReading(orientation, angular, specific_force)

    def roll_pitch_yaw(self):
        """Return the body's ZYX Euler angles ``(roll, pitch, yaw)`` (rad), ground truth."""
        _, orientation = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=self._cid)
        return np.array(p.getEulerFromQuaternion(orientation))

    def wheel_contacts(self):
        """Return one :class:`WheelContact` per wheel, in command order."""
        cid = self._cid
        result = []
        terrain = set(self.ground_ids + self.obstacle_ids)
        for name, j in zip(WHEEL_JOINTS, self._wheels):
            points = [c for c in p.getContactPoints(bodyA=self.robot_id, linkIndexA=j,
                                                    physicsClientId=cid) if c[2] in terrain]
            forces = np.array([c[9] for c in points])
            total = float(forces.sum()) if points else 0.0
            if total > 1e-9:
                positions = np.array([c[6] for c in points])
                point = (forces[:, None] * positions).sum(axis=0) / total
                strongest = points[int(np.argmax(forces))]
                on_obstacle = strongest[2] not in self.ground_ids
            else:
                point, on_obstacle = np.full(3, np.nan), False
            result.append(WheelContact(name, total > 1e-9, point, total, bool(on_obstacle)))
        return result

    def link_position(self, link_name):
        """Return the world position (m) of a link's URDF frame, e.g. ``'front_axel'``."""
        for j in range(p.getNumJoints(self.robot_id, physicsClientId=self._cid)):
            info = p.getJointInfo(self.robot_id, j, physicsClientId=self._cid)
            if info[12].decode() == link_name:
                state = p.getLinkState(self.robot_id, j, computeForwardKinematics=True,
                                       physicsClientId=self._cid)
                return np.array(state[4])
        raise KeyError(f'no link named {link_name!r}')

    def close(self):
        """Disconnect the pybullet client (idempotent)."""
        if self._cid is not None and self._cid >= 0:
            try:
                p.disconnect(physicsClientId=self._cid)
            except p.error:  # already disconnected
                pass
        self._cid = None

    def __enter__(self):
        """Use the plant as a context manager that closes it."""
        return self

    def __exit__(self, *exc):
        """Close the plant."""
        self.close()

