"""The pybullet world of a scenario: the ground, the obstacles and the rover as spawned.

:func:`build_terrain` makes the ground and the scenario's obstacles in a physics client;
:func:`spawn_rover` loads the URDF at the start pose with its joints set up as the plant drives
them. Rough ground (a ``heightfield`` obstacle) is a pybullet ``GEOM_HEIGHTFIELD`` ringed by
four flat slabs whose tops are the ground z = 0; ramps and bumps are convex meshes
(``meshes.py``), boxes pybullet boxes.

Friction: pybullet multiplies the two bodies' coefficients; the wheels have 1.0, so the contact
friction is the scenario's ground friction. pybullet's default artificial link damping (0.04) is
switched off, so the only losses are the joint damping and the contacts.
"""

from dataclasses import dataclass
import math

from duaxel_control.resources import urdf_path
from duaxel_control.sim.bullet import p
from duaxel_control.sim.meshes import bump_vertices, prism_indices, ramp_vertices
from duaxel_control.sim.obstacles import Box, Heightfield, Ramp
from duaxel_control.sim.sensor_model import JOINT_NAMES, PASSIVE_JOINTS, WHEEL_JOINTS
from duaxel_control.sim.terrain import gaussian_heightfield, height_at

#: Half-size (m) of the flat slabs around a heightfield and their thickness.
SLAB_REACH = 200.0
SLAB_THICKNESS = 1.0
#: The obstacles' colour in the GUI.
_OBSTACLE_RGBA = [0.5, 0.4, 0.3, 1.0]


@dataclass(frozen=True)
class Terrain:
    """The terrain's bodies in one client.

    ``ground_ids``: the ground plane, or the slabs around a heightfield; ``obstacle_ids``: the
    obstacles, the heightfield last; ``heightfield``: ``(xs, ys, heights)`` of the rough ground
    (m, world frame; ``None`` without one) and ``heightfield_id`` its body.
    """

    ground_ids: list
    obstacle_ids: list
    heightfield: tuple = None
    heightfield_id: int = None

    def height(self, x, y):
        """The nominal ground height (m) at world (x, y): the heightfield's, else 0."""
        if self.heightfield is None:
            return 0.0
        return height_at(*self.heightfield, x, y)


@dataclass(frozen=True)
class Rover:
    """The spawned rover: its body id and joint indices (all seven, the wheels, the passive)."""

    robot_id: int
    joint_index: dict
    joints: list
    wheels: list
    passive: list


def build_terrain(cid, scenario, wheel_separation, gui=False):
    """The ground and the obstacles of ``scenario`` in client ``cid``, as a :class:`Terrain`.

    An obstacle's lateral position needs the rover's ``wheel_separation`` (m, ``side``).
    """
    ground = scenario.ground
    rough = scenario.heightfield
    heightfield = heightfield_id = None
    if rough is None:
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        ground_ids = [p.createMultiBody(0, plane, physicsClientId=cid)]
    else:
        heightfield, heightfield_id, ground_ids = _rough_ground(cid, rough, gui)
    obstacle_ids = [_obstacle_body(cid, obstacle, wheel_separation, gui)
                    for obstacle in scenario.obstacles if not isinstance(obstacle, Heightfield)]
    if heightfield is not None:
        obstacle_ids.append(heightfield_id)
    for body in ground_ids + obstacle_ids:
        p.changeDynamics(body, -1, lateralFriction=ground.friction,
                         restitution=ground.restitution, physicsClientId=cid)
    return Terrain(ground_ids, obstacle_ids, heightfield, heightfield_id)


def _obstacle_body(cid, obstacle, wheel_separation, gui):
    """One ramp, box or bump as a static body."""
    y = obstacle.lateral_position(wheel_separation)
    orientation = p.getQuaternionFromEuler((0.0, 0.0, obstacle.yaw))
    visual = -1
    if isinstance(obstacle, Box):
        half = [obstacle.length / 2, obstacle.width / 2, obstacle.height / 2]
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        position = (obstacle.x, y, obstacle.height / 2)
        if gui:
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=_OBSTACLE_RGBA,
                                         physicsClientId=cid)
    else:
        if isinstance(obstacle, Ramp):
            vertices = ramp_vertices(obstacle.up_length, obstacle.top_length,
                                     obstacle.down_length, obstacle.height, obstacle.width)
        else:
            vertices = bump_vertices(obstacle.length, obstacle.height, obstacle.width)
        # No indices: pybullet takes the vertices' convex hull as the collision shape.
        shape = p.createCollisionShape(p.GEOM_MESH, vertices=vertices.tolist(),
                                       physicsClientId=cid)
        if gui:
            visual = p.createVisualShape(
                p.GEOM_MESH, vertices=vertices.tolist(), indices=prism_indices(len(vertices) // 2),
                rgbaColor=_OBSTACLE_RGBA, physicsClientId=cid)
        position = (obstacle.x, y, 0.0)
    return p.createMultiBody(0, shape, visual, basePosition=position,
                             baseOrientation=orientation, physicsClientId=cid)


def _rough_ground(cid, rough, gui):
    """A heightfield over ``rough.extent`` and four slabs (tops at z = 0) around it.

    An infinite plane at z = 0 would poke through the field wherever it dips below 0, so
    the flat ground is made of four boxes that leave the extent open. pybullet centres a
    heightfield on its bounding box: x and y about the grid's middle, z about the middle of
    the height range ``(h_min + h_max) / 2``; the body is placed to undo that, so the grid
    node ``[i, j]`` is at ``(xs[i], ys[j], heights[i, j])`` in the world (the test checks
    it with rays). Returns ``((xs, ys, heights), the field's body id, the slab body ids)``.
    """
    xs, ys, heights = gaussian_heightfield(
        rough.seed, rough.rms_height, rough.correlation_length, rough.extent, rough.cell,
        rough.blend_width)
    nx, ny = heights.shape
    cell = rough.cell
    # pybullet's data is row-major with x fastest: data[i + j * nx] is node (i, j).
    data = heights.T.ravel().tolist()
    shape = p.createCollisionShape(
        p.GEOM_HEIGHTFIELD, meshScale=[cell, cell, 1.0], heightfieldData=data,
        numHeightfieldRows=nx, numHeightfieldColumns=ny, physicsClientId=cid)
    centre = ((xs[0] + xs[-1]) / 2, (ys[0] + ys[-1]) / 2,
              (float(heights.min()) + float(heights.max())) / 2)
    field_id = p.createMultiBody(0, shape, -1, basePosition=centre, physicsClientId=cid)
    if gui:
        p.changeVisualShape(field_id, -1, rgbaColor=[0.5, 0.45, 0.35, 1.0], physicsClientId=cid)
    x_min, x_max, y_min, y_max = xs[0], xs[-1], ys[0], ys[-1]
    reach, thick = SLAB_REACH, SLAB_THICKNESS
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
    return (xs, ys, heights), field_id, ids


def spawn_rover(cid, start, geometry, terrain, joint_damping, urdf=None):
    """Load the URDF at the ``start`` pose above ``terrain``; returns the :class:`Rover`.

    base_link sits b + r above the wheel contacts and a millimetre of air higher, so the rover
    does not start in penetration (on rough ground: above the highest point under the wheels).
    The passive steer and roll joints get their motors switched off and ``joint_damping``
    (N m s/rad); the wheels friction 1.0 and no joint damping; no link has pybullet's default
    artificial damping.
    """
    g = geometry
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    lift = max(terrain.height(start.x + c * px - s * py, start.y + s * px + c * py)
               for px in (-g.wheelbase / 2, g.wheelbase / 2)
               for py in (-g.wheel_separation / 2, g.wheel_separation / 2))
    robot_id = p.loadURDF(
        str(urdf or urdf_path()), basePosition=(start.x, start.y, max(lift, 0.0)
                                                + g.axle_drop + g.wheel_radius + 1e-3),
        baseOrientation=p.getQuaternionFromEuler((0.0, 0.0, start.yaw)),
        useFixedBase=False, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    index = {}
    for j in range(p.getNumJoints(robot_id, physicsClientId=cid)):
        info = p.getJointInfo(robot_id, j, physicsClientId=cid)
        index[info[1].decode()] = j
    missing = [n for n in JOINT_NAMES if n not in index]
    if missing:
        raise RuntimeError(f'URDF lacks joint(s): {", ".join(missing)}')
    rover = Rover(robot_id, index, [index[n] for n in JOINT_NAMES],
                  [index[n] for n in WHEEL_JOINTS], [index[n] for n in PASSIVE_JOINTS])
    for link in [-1] + list(range(p.getNumJoints(robot_id, physicsClientId=cid))):
        p.changeDynamics(robot_id, link, linearDamping=0.0, angularDamping=0.0,
                         physicsClientId=cid)
    for j in rover.wheels:
        p.changeDynamics(robot_id, j, lateralFriction=1.0, spinningFriction=0.0,
                         rollingFriction=0.0, jointDamping=0.0, physicsClientId=cid)
    for j in rover.passive:
        # The default motor would hold the joint at its velocity target: switch it off.
        p.setJointMotorControl2(robot_id, j, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                force=0.0, physicsClientId=cid)
        p.changeDynamics(robot_id, j, jointDamping=joint_damping, physicsClientId=cid)
    return rover
