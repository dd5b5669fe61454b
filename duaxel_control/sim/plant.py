"""A headless pybullet plant of the DuAxel rover: the physics stand-in for a Gazebo diff-drive.

:class:`DuAxelPlant` owns one pybullet client (``DIRECT`` unless ``gui``), so several plants can
live in one process. It loads ``urdf/duaxel.urdf`` at a scenario's start pose, builds the ground
and the scenario's obstacles, and steps the physics at a fixed rate. No ROS here: the node
``sim_node.py`` wraps it.

Conventions (``docs/conventions.md``): REP-103 world frame (x forward, y left, z up), SI units,
quaternions ``[x, y, z, w]``. Wheel commands are joint velocities in rad/s in the order
``[rear_left, rear_right, front_left, front_right]``; positive drives the rover forward. The
steering joints and the front roll joint are passive (motor off, small viscous damping); the
wheels are velocity-controlled motors with a torque limit, like ros2_control's velocity interface.

Friction: pybullet multiplies the two bodies' coefficients; the wheels have 1.0, so the contact
friction is the scenario's ground friction. pybullet's default artificial link damping (0.04) is
switched off, so the only losses are the joint damping and the contacts.

Sensors: :meth:`DuAxelPlant.imu` and :meth:`DuAxelPlant.measured_joint_state` are what a rover's
IMU and encoders would report, with the scenario's :class:`~.sensor_profiles.Sensors` model (white
noise, Gauss-Markov biases, encoder quantisation; see
:class:`~.sensor_model.SensorModel`), seeded by ``seed``; :meth:`~DuAxelPlant.joint_state`,
:meth:`~DuAxelPlant.base_pose` and :meth:`~DuAxelPlant.roll_pitch_yaw` are ground truth. Rough
ground (a ``heightfield`` obstacle) is a pybullet ``GEOM_HEIGHTFIELD`` ringed by four flat slabs
whose tops are the ground z = 0; ramps and bumps are convex meshes (``meshes.py``).

Faults: the scenario's ``faults:`` (:class:`~.faults.FaultSchedule`, :attr:`DuAxelPlant.faults`)
on the plant's clock. A push is an external force and torque on the base at its centre of mass,
world frame, applied before every physics step of its window (pybullet clears external forces
after each step); the gyro events act in the sensor model; the dropouts in ``duaxel_sim``.
"""

import ctypes
from dataclasses import dataclass
import importlib
import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

from duaxel_control.geometry import Geometry
from duaxel_control.resources import urdf_path
from duaxel_control.rotations import quaternion_matrix, rotation_between
from duaxel_control.sim.faults import FaultSchedule
from duaxel_control.sim.meshes import bump_vertices, prism_indices, ramp_vertices
from duaxel_control.sim.sensor_model import JOINT_NAMES, PASSIVE_JOINTS, SensorModel, WHEEL_JOINTS
from duaxel_control.sim.terrain import gaussian_heightfield, height_at


def _import_without_banner(name):
    """Import the C extension ``name`` with whatever its initialisation prints kept quiet.

    pybullet's module initialisation prints ``pybullet build time: ...`` on stderr (C
    ``printf``), which would open every simulator start and experiment with a line that looks
    like a problem: file descriptor 2 points at ``/dev/null`` for the import only (Python's
    ``sys.stderr`` and the C streams flushed first, so nothing of ours is lost). An import that
    fails still raises.
    """
    if name in sys.modules:
        return sys.modules[name]
    libc = ctypes.CDLL(None)
    sys.stderr.flush()
    libc.fflush(None)
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        module = importlib.import_module(name)
        libc.fflush(None)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return module


p = _import_without_banner('pybullet')

GRAVITY = 9.81  # m/s^2
_GRAVITY_WORLD = np.array([0.0, 0.0, -GRAVITY])


def urdf_geometry(path=None):
    """Read the rover :class:`~duaxel_control.geometry.Geometry` from the URDF.

    L = distance between the steering joints along x, d = distance between the left and right
    wheel joints, b = the wheel joints' drop below the steering joint, r = the rear left wheel's
    visual cylinder radius (its collision shape is a sphere of the same radius).

    >>> g = urdf_geometry()
    >>> (g.wheelbase, g.wheel_separation, g.wheel_radius, g.axle_drop)
    (1.2, 1.0, 0.25, 0.15)
    """
    root = ET.parse(str(path or urdf_path())).getroot()
    joints = {j.get('name'): j for j in root.findall('joint')}  # not <ros2_control>'s

    def origin(name):
        xyz = joints[name].find('origin').get('xyz').split()
        return np.array([float(v) for v in xyz])

    wheel = next(link for link in root.iter('link') if link.get('name') == 'rear_left_wheel')
    cylinder = wheel.find('visual/geometry/cylinder')
    left, right = origin('rear_left_wheel_joint'), origin('rear_right_wheel_joint')
    return Geometry(
        wheelbase=round(float(origin('front_roll_joint')[0] - origin('rear_steer_joint')[0]), 9),
        wheel_separation=round(float(left[1] - right[1]), 9),
        wheel_radius=float(cylinder.get('radius')),
        axle_drop=round(float(-left[2]), 9),
    )


@dataclass(frozen=True)
class ImuReading:
    """An IMU sample at the base_link origin.

    ``orientation_xyzw``: the body's orientation, the body-to-world rotation ``R_WB`` as a unit
    quaternion ``[x, y, z, w]`` (a vector in base_link maps to the world as ``R_WB v``);
    ``angular_velocity`` (rad/s) and ``linear_acceleration`` (m/s^2, specific force: +9.81 on z
    when level and still) in the body frame.
    """

    orientation_xyzw: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


@dataclass(frozen=True)
class BasePose:
    """Ground truth of base_link, all in the world frame.

    Position (m), orientation ``[x, y, z, w]``, linear (m/s) and angular (rad/s) velocity.
    """

    position: np.ndarray
    orientation_xyzw: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray


@dataclass(frozen=True)
class WheelContact:
    """One wheel's contact with the terrain.

    ``point``: the normal-force-weighted mean contact point on the terrain (world frame, m; NaN
    when not in contact); ``normal_force`` (N, summed); ``on_obstacle``: touching an obstacle
    rather than the ground plane.
    """

    wheel: str
    in_contact: bool
    point: np.ndarray
    normal_force: float
    on_obstacle: bool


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
        self._build_terrain()
        self._spawn_robot(urdf)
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
    # world building

    def _build_terrain(self):
        cid = self._cid
        ground = self.scenario.ground
        self.obstacle_ids = []
        self.heightfield = None
        rough = self.scenario.heightfield
        if rough is None:
            plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
            self.ground_id = p.createMultiBody(0, plane, physicsClientId=cid)
            self.ground_ids = [self.ground_id]
        else:
            self.ground_ids = self._build_rough_ground(rough)
            self.ground_id = self.ground_ids[0]
        d = self.geometry.wheel_separation
        for obstacle in self.scenario.obstacles:
            kind = type(obstacle).__name__
            if kind == 'Heightfield':
                continue
            y = obstacle.lateral_position(d)
            orientation = p.getQuaternionFromEuler((0.0, 0.0, obstacle.yaw))
            if kind == 'Box':
                shape = p.createCollisionShape(
                    p.GEOM_BOX, halfExtents=[obstacle.length / 2, obstacle.width / 2,
                                             obstacle.height / 2], physicsClientId=cid)
                position = (obstacle.x, y, obstacle.height / 2)
                visual = -1
                if self.gui:
                    visual = p.createVisualShape(
                        p.GEOM_BOX, halfExtents=[obstacle.length / 2, obstacle.width / 2,
                                                 obstacle.height / 2],
                        rgbaColor=[0.5, 0.4, 0.3, 1.0], physicsClientId=cid)
            else:
                if kind == 'Ramp':
                    vertices = ramp_vertices(obstacle.up_length, obstacle.top_length,
                                             obstacle.down_length, obstacle.height, obstacle.width)
                else:
                    vertices = bump_vertices(obstacle.length, obstacle.height, obstacle.width)
                # No indices: pybullet takes the vertices' convex hull as the collision shape.
                shape = p.createCollisionShape(p.GEOM_MESH, vertices=vertices.tolist(),
                                               physicsClientId=cid)
                visual = -1
                if self.gui:
                    visual = p.createVisualShape(
                        p.GEOM_MESH, vertices=vertices.tolist(),
                        indices=prism_indices(len(vertices) // 2),
                        rgbaColor=[0.5, 0.4, 0.3, 1.0], physicsClientId=cid)
                position = (obstacle.x, y, 0.0)
            body = p.createMultiBody(0, shape, visual, basePosition=position,
                                     baseOrientation=orientation, physicsClientId=cid)
            self.obstacle_ids.append(body)
        if self.heightfield is not None:
            self.obstacle_ids.append(self.heightfield_id)
        for body in self.ground_ids + self.obstacle_ids:
            p.changeDynamics(body, -1, lateralFriction=ground.friction,
                             restitution=ground.restitution, physicsClientId=cid)

    #: Half-size (m) of the flat slabs around a heightfield and their thickness.
    SLAB_REACH = 200.0
    SLAB_THICKNESS = 1.0

    def _build_rough_ground(self, rough):
        """A heightfield over ``rough.extent`` and four slabs (tops at z = 0) around it.

        An infinite plane at z = 0 would poke through the field wherever it dips below 0, so
        the flat ground is made of four boxes that leave the extent open. pybullet centres a
        heightfield on its bounding box: x and y about the grid's middle, z about the middle of
        the height range ``(h_min + h_max) / 2``; the body is placed to undo that, so the grid
        node ``[i, j]`` is at ``(xs[i], ys[j], heights[i, j])`` in the world (the test checks
        it with rays). Returns the slab body ids; the field itself goes in ``obstacle_ids``.
        """
        cid = self._cid
        xs, ys, heights = gaussian_heightfield(
            rough.seed, rough.rms_height, rough.correlation_length, rough.extent, rough.cell,
            rough.blend_width)
        self.heightfield = (xs, ys, heights)
        nx, ny = heights.shape
        cell = rough.cell
        # pybullet's data is row-major with x fastest: data[i + j * nx] is node (i, j).
        data = heights.T.ravel().tolist()
        shape = p.createCollisionShape(
            p.GEOM_HEIGHTFIELD, meshScale=[cell, cell, 1.0], heightfieldData=data,
            numHeightfieldRows=nx, numHeightfieldColumns=ny, physicsClientId=cid)
        centre = ((xs[0] + xs[-1]) / 2, (ys[0] + ys[-1]) / 2,
                  (float(heights.min()) + float(heights.max())) / 2)
        visual = -1
        self.heightfield_id = p.createMultiBody(0, shape, visual, basePosition=centre,
                                                physicsClientId=cid)
        if self.gui:
            p.changeVisualShape(self.heightfield_id, -1, rgbaColor=[0.5, 0.45, 0.35, 1.0],
                                physicsClientId=cid)
        x_min, x_max, y_min, y_max = xs[0], xs[-1], ys[0], ys[-1]
        reach, thick = self.SLAB_REACH, self.SLAB_THICKNESS
        slabs = (  # (x_lo, x_hi, y_lo, y_hi): behind, ahead, right of and left of the extent
            (x_min - reach, x_min, -reach, reach), (x_max, x_max + reach, -reach, reach),
            (x_min, x_max, -reach, y_min), (x_min, x_max, y_max, reach))
        ids = []
        for x_lo, x_hi, y_lo, y_hi in slabs:
            half = [(x_hi - x_lo) / 2, (y_hi - y_lo) / 2, thick / 2]
            box = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
            ids.append(p.createMultiBody(
                0, box, -1, basePosition=[(x_lo + x_hi) / 2, (y_lo + y_hi) / 2, -thick / 2],
                physicsClientId=cid))
        return ids

    def terrain_height(self, x, y):
        """The nominal ground height (m) at world (x, y): the heightfield's, else 0.

        Obstacles other than the heightfield are not included (use a ray test for those).
        """
        if self.heightfield is None:
            return 0.0
        return height_at(*self.heightfield, x, y)

    def _spawn_robot(self, urdf):
        cid = self._cid
        g = self.geometry
        start = self.scenario.start
        # base_link sits b + r above the wheel contacts; a millimetre of air avoids a start
        # in penetration (on rough ground: above the highest point under the wheels).
        c, s = math.cos(start.yaw), math.sin(start.yaw)
        lift = max(self.terrain_height(start.x + c * px - s * py, start.y + s * px + c * py)
                   for px in (-g.wheelbase / 2, g.wheelbase / 2)
                   for py in (-g.wheel_separation / 2, g.wheel_separation / 2))
        self.robot_id = p.loadURDF(
            str(urdf or urdf_path()), basePosition=(start.x, start.y, max(lift, 0.0)
                                                    + g.axle_drop + g.wheel_radius + 1e-3),
            baseOrientation=p.getQuaternionFromEuler((0.0, 0.0, start.yaw)),
            useFixedBase=False, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        index = {}
        for j in range(p.getNumJoints(self.robot_id, physicsClientId=cid)):
            info = p.getJointInfo(self.robot_id, j, physicsClientId=cid)
            index[info[1].decode()] = j
        missing = [n for n in JOINT_NAMES if n not in index]
        if missing:
            raise RuntimeError(f'URDF lacks joint(s): {", ".join(missing)}')
        self._joint_index = index
        self._joints = [index[n] for n in JOINT_NAMES]
        self._wheels = [index[n] for n in WHEEL_JOINTS]
        self._passive = [index[n] for n in PASSIVE_JOINTS]
        for link in [-1] + list(range(p.getNumJoints(self.robot_id, physicsClientId=cid))):
            p.changeDynamics(self.robot_id, link, linearDamping=0.0, angularDamping=0.0,
                             physicsClientId=cid)
        for j in self._wheels:
            p.changeDynamics(self.robot_id, j, lateralFriction=1.0, spinningFriction=0.0,
                             rollingFriction=0.0, jointDamping=0.0, physicsClientId=cid)
        for j in self._passive:
            # The default motor would hold the joint at its velocity target: switch it off.
            p.setJointMotorControl2(self.robot_id, j, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                    force=0.0, physicsClientId=cid)
            p.changeDynamics(self.robot_id, j, jointDamping=self.joint_damping,
                             physicsClientId=cid)
        self._apply_wheel_commands()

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

