"""The library controller on the pybullet plant, without ROS: the tests' closed loop.

Each control period (``per`` physics steps, 5 at 240 Hz: 48 Hz) :meth:`LibraryLoop.read` takes
the plant's joint readings (ground truth, or the encoders' with ``measured``) and its IMU, and
:meth:`LibraryLoop.drive` runs one step of
:class:`~duaxel_control.controller.DuAxelController` on them and steps the plant with its wheel
speeds. The caller decides the twist between the two (a fixed drive, a path follower on an
odometry), so the loop is the same for every test that needs one.
"""

from duaxel_control.controller import ControllerConfig, DuAxelController, RoverState
from duaxel_control.planar_odometry import OdometryInputs
from duaxel_control.ros_conversions import quaternion_to_rpy

WHEELS = ('rear_left_wheel_joint', 'rear_right_wheel_joint', 'front_left_wheel_joint',
          'front_right_wheel_joint')


class Reading(OdometryInputs):
    """One period's inputs, as the controller and the odometry take them (rad, rad/s, s)."""

    __slots__ = ()

    def odometry_args(self):
        """The arguments of ``Odometry3D.update`` / ``PlanarOdometry.update``, in order."""
        return tuple(self)

    def rover_state(self):
        """The controller's :class:`~duaxel_control.controller.RoverState`."""
        return RoverState(self.steer_rear, self.steer_front, self.front_roll, self.body_roll,
                          self.body_pitch, self.wheel_rates)


class LibraryLoop:
    """A :class:`DuAxelController` of gain ``kp`` driving ``plant``, one period at a time."""

    def __init__(self, plant, kp, *, measured=False, per=5):
        self.plant = plant
        self.controller = DuAxelController(ControllerConfig(plant.geometry, kp=kp))
        self.measured = measured
        self.per = per
        self.dt = per / plant.physics_rate

    def read(self):
        """The plant's joint and IMU readings now (the IMU's tilt from its orientation)."""
        plant = self.plant
        names, positions, velocities = (plant.measured_joint_state() if self.measured
                                        else plant.joint_state())
        joint = {n: (q, w) for n, q, w in zip(names, positions, velocities)}
        imu = plant.imu()
        tilt, _ = quaternion_to_rpy(*imu.orientation_xyzw)
        return Reading(self.dt, tuple(joint[n][1] for n in WHEELS), joint['rear_steer_joint'][0],
                       joint['front_steer_joint'][0], joint['front_roll_joint'][0], tilt.roll,
                       tilt.pitch, tuple(imu.angular_velocity))

    def drive(self, linear, angular, reading):
        """One controller step for the twist ``(linear m/s, angular rad/s)``; step the plant."""
        step = self.controller.step(linear, angular, reading.rover_state(), reading.dt)
        self.plant.set_wheel_commands(step.wheel_speeds)
        self.plant.step(self.per)
        return step
