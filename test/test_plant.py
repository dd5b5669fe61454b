"""The pybullet plant on its own (no ROS): kinematics it must reproduce, sensors, determinism.

Geometry (urdf/duaxel.urdf): L = 1.2 m between the steering joints, d = 1.0 m between the
wheels of an Axel, r = 0.25 m, b = 0.15 m. At rest on level ground the wheels touch the ground
at x = +-L/2, y = +-d/2 and base_link is b + r = 0.4 m up.
"""

import math

import numpy as np
import pybullet as p
import pytest

from duaxel_control.resources import scenario_path
from duaxel_control.rotations import quaternion_matrix, rotation_between
from duaxel_control.sim.plant import DuAxelPlant
from duaxel_control.sim.sensor_model import JOINT_NAMES, PASSIVE_JOINTS, WHEEL_JOINTS
from duaxel_control.sim.scenario import load_scenario, parse_scenario
from duaxel_control.sim.sensor_profiles import Sensors

pytestmark = pytest.mark.sim

L, D, R, B = 1.2, 1.0, 0.25, 0.15
RATE = 240
#: Noiseless sensors: the tests of exact IMU values use them (the default is realistic).
IDEAL = Sensors.from_profile('ideal')


def flat():
    return load_scenario(scenario_path('flat'))


def ramp_scenario(side='right', x=1.0, height=0.12):
    """A short run-up: the ramp's up-slope starts 0.4 m ahead of the front wheels (at x = 0.6)."""
    return parse_scenario({'obstacles': [{
        'type': 'ramp', 'side': side, 'x': x, 'up_length': 0.6, 'top_length': 0.8,
        'down_length': 0.6, 'height': height, 'width': 0.5}]})


@pytest.fixture
def make_plant():
    plants = []

    def make(scenario=None, **kwargs):
        plant = DuAxelPlant(scenario or flat(), **kwargs)
        plants.append(plant)
        return plant
    yield make
    for plant in plants:
        plant.close()


def yaw_of(plant):
    return plant.roll_pitch_yaw()[2]


def test_rover_settles_on_its_wheels_at_the_geometry_height(make_plant):
    plant = make_plant()
    assert plant.time == 0.0
    pose = plant.base_pose()
    assert pose.position[2] == pytest.approx(B + R, abs=0.002)
    assert np.abs(pose.linear_velocity).max() < 1e-3
    contacts = plant.wheel_contacts()
    assert [c.wheel for c in contacts] == list(WHEEL_JOINTS)
    expected = [(-L / 2, D / 2), (-L / 2, -D / 2), (L / 2, D / 2), (L / 2, -D / 2)]
    for contact, (x, y) in zip(contacts, expected):
        assert contact.in_contact and not contact.on_obstacle
        assert contact.point == pytest.approx([x, y, 0.0], abs=0.002)
    # the normal forces carry the whole rover: 81 kg * 9.81 m/s^2
    assert sum(c.normal_force for c in contacts) == pytest.approx(81.0 * 9.81, rel=0.01)


def test_equal_wheel_speeds_on_flat_ground_drive_straight_at_omega_r(make_plant):
    plant = make_plant()
    omega = 4.0  # rad/s -> 1 m/s
    plant.set_wheel_commands([omega] * 4)
    plant.step(RATE)  # 1 s to spin up
    x1, t1 = plant.base_pose().position[0], plant.time
    while plant.base_pose().position[0] < 5.0:
        plant.step(24)
    pose = plant.base_pose()
    speed = (pose.position[0] - x1) / (plant.time - t1)
    assert speed == pytest.approx(omega * R, rel=0.02)
    assert abs(math.degrees(yaw_of(plant))) < 0.1
    assert abs(pose.position[1]) < 0.01
    steer = plant.joint_positions()
    assert abs(steer['rear_steer_joint']) < 1e-3 and abs(steer['front_steer_joint']) < 1e-3


@pytest.mark.parametrize('axel, faster, sign', [
    ('rear', 'right', +1), ('rear', 'left', -1), ('front', 'right', +1), ('front', 'left', -1)])
def test_a_faster_wheel_steers_that_axel_towards_the_other_side(make_plant, axel, faster, sign):
    """A faster right wheel yaws its Axel CCW: that Axel's steer angle grows positive.

    The Axel's wheels run at 1 -+ 0.1 rad/s (mean 1 rad/s, like the other Axel, so the two
    steering joints keep their distance): a yaw rate of (v_r - v_l) / d = 0.05 rad/s.
    """
    plant = make_plant()
    fast, slow = 1.1, 0.9
    pair = [slow, fast] if faster == 'right' else [fast, slow]
    commands = pair + [1.0, 1.0] if axel == 'rear' else [1.0, 1.0] + pair
    plant.set_wheel_commands(commands)
    plant.step(2 * RATE)
    steer = plant.joint_positions()
    own, other = steer[f'{axel}_steer_joint'], steer[
        f"{'front' if axel == 'rear' else 'rear'}_steer_joint"]
    assert sign * own > 0.05  # kinematics: ~0.1 rad after 2 s, less the body's own yaw
    assert abs(own) > 3 * abs(other)


def drive_over_ramp(plant, until_x, speed=0.3, every=12):
    """Drive at ``speed`` (m/s) until base_link passes ``until_x``; log the state every step."""
    plant.set_wheel_commands([speed / R] * 4)
    log = []
    while plant.base_pose().position[0] < until_x:
        plant.step(every)
        contacts = plant.wheel_contacts()
        log.append({
            'x': plant.base_pose().position[0],
            'rpy': plant.roll_pitch_yaw(),
            'joints': plant.joint_positions(),
            'z': [c.point[2] if c.in_contact else math.nan for c in contacts],
            'on_obstacle': [c.on_obstacle for c in contacts],
        })
    return log


def test_right_wheels_on_a_ramp_roll_the_front_axel_by_the_ramp_geometry(make_plant):
    """The front Axel rolls right side up (negative) as its right wheel climbs, by -asin(h/d).

    The rear Axel has no roll joint: while both rear wheels are on flat ground the body's roll is
    held at 0, so the front roll joint alone absorbs the front wheels' height difference. With
    the front-right wheel on the ramp's flat top (height h) and the front-left on the ground, the
    axle line between the wheel centres rises by h over d: rotating it about x by phi lifts the
    right wheel (y = -d/2) by -(d/2) sin(phi) and drops the left by the same, so
    h = -d sin(phi) and phi = -asin(h/d) = -0.1203 rad for h = 0.12 m. (The body pitches by
    about h/(2L) nose up; the roll about the pitched x axis differs from this at second order.)
    Later, with both right wheels on the top (rear too), the body itself rolls by -asin(h/d) and
    the front Axel is level with it; once the front is back down, front roll = +asin(h/d).
    """
    h, ramp_x = 0.12, 1.0
    plant = make_plant(ramp_scenario('right', x=ramp_x, height=h))
    log = drive_over_ramp(plant, until_x=2.9)
    predicted = -math.asin(h / D)
    rear_flat = [not s['on_obstacle'][0] and not s['on_obstacle'][1] for s in log]

    # first contact: the front-right wheel goes up while the rear is flat -> roll negative
    first = next(i for i, s in enumerate(log) if s['on_obstacle'][3])
    assert rear_flat[first]
    later = log[first + 5]
    assert later['on_obstacle'][3] and later['joints']['front_roll_joint'] < -0.005

    # front-right wheel on the middle of the flat top (front contact at x = base + L/2)
    top_start, top_end = ramp_x + 0.6, ramp_x + 0.6 + 0.8
    on_top = [s for s, flat_rear in zip(log, rear_flat)
              if flat_rear and top_start + 0.15 < s['x'] + L / 2 < top_end - 0.15]
    assert len(on_top) >= 5
    for s in on_top:
        assert s['z'][3] == pytest.approx(h, abs=0.003)  # the wheel really is up there
        assert s['joints']['front_roll_joint'] == pytest.approx(predicted, rel=0.10)
        assert abs(s['rpy'][0]) < 0.01  # body roll held by the rear Axel

    # the rear-right wheel on the top, the front back on flat ground (the top, 0.8 m, is shorter
    # than L, so both right wheels are never on it together): the body rolls by -asin(h/d) and
    # the front Axel, level on the ground, rolls back by +asin(h/d) relative to it
    ramp_end = ramp_x + 2.0
    rear_up = [s for s in log if top_start + 0.15 < s['x'] - L / 2 < top_end - 0.15
               and s['x'] + L / 2 > ramp_end + 0.1]
    assert len(rear_up) >= 5
    for s in rear_up:
        assert s['rpy'][0] == pytest.approx(predicted, rel=0.10)
        assert s['joints']['front_roll_joint'] == pytest.approx(-predicted, rel=0.10)


def test_left_ramp_rolls_the_front_axel_left_side_up(make_plant):
    plant = make_plant(ramp_scenario('left'))
    log = drive_over_ramp(plant, until_x=1.3)
    assert max(s['joints']['front_roll_joint'] for s in log) == pytest.approx(
        math.asin(0.12 / D), rel=0.10)


def test_terrain_is_built_where_the_scenario_puts_it(make_plant):
    """Vertical rays onto the ramp, box and bump find the heights of their profiles."""
    scenario = parse_scenario({'obstacles': [
        {'type': 'ramp', 'side': 'right', 'x': 2.0, 'up_length': 0.6, 'top_length': 0.8,
         'down_length': 0.4, 'height': 0.12, 'width': 0.5},
        {'type': 'box', 'x': 2.0, 'y': 3.0, 'length': 1.0, 'width': 0.4, 'height': 0.2,
         'yaw': math.pi / 2},
        {'type': 'bump', 'x': 5.0, 'side': 'left', 'length': 0.6, 'height': 0.1, 'width': 0.5},
    ]})
    plant = make_plant(scenario)

    def height(x, y):
        hit = p.rayTest([x, y, 2.0], [x, y, -1.0], physicsClientId=plant.client_id)[0]
        return hit[3][2]

    margin = 0.002  # pybullet's convex-hull collision margin puts the surface ~1 mm proud
    assert height(2.3, -0.5) == pytest.approx(0.06, abs=margin)  # half-way up the slope
    assert height(3.0, -0.5) == pytest.approx(0.12, abs=margin)  # the top
    assert height(3.6, -0.5) == pytest.approx(0.06, abs=margin)  # half-way down (0.4 m)
    assert height(3.0, -0.2) == pytest.approx(0.0, abs=margin)   # beside it (width 0.5)
    assert height(2.0, 3.45) == pytest.approx(0.2, abs=margin)   # yawed box: 1 m along y
    assert height(2.3, 3.0) == pytest.approx(0.0, abs=margin)    # ... and 0.4 m along x
    assert height(5.0, 0.5) == pytest.approx(0.1, abs=margin)    # bump crest
    # circular segment, chord 0.6, rise 0.1: radius 0.5, at x = 0.2 from the crest
    assert height(5.2, 0.5) == pytest.approx(math.sqrt(0.25 - 0.04) - 0.4, abs=0.004)


def test_imu_at_rest_is_level_still_and_feels_gravity_up(make_plant):
    plant = make_plant(sensors=IDEAL)
    reading = plant.imu()
    assert np.linalg.norm(reading.orientation_xyzw) == pytest.approx(1.0, abs=1e-12)
    assert reading.orientation_xyzw == pytest.approx([0, 0, 0, 1], abs=1e-4)
    assert reading.angular_velocity == pytest.approx([0, 0, 0], abs=1e-4)
    assert reading.linear_acceleration == pytest.approx([0, 0, 9.81], abs=0.01)


def test_imu_measures_forward_acceleration_and_yaw_rate_in_the_body_frame(make_plant):
    """Spin-up along a rotated heading: acceleration shows on body x, not on world x."""
    scenario = parse_scenario({'start': {'x': 0.0, 'y': 0.0, 'yaw': math.pi / 2}})
    plant = make_plant(scenario, sensors=IDEAL)
    plant.set_wheel_commands([2.0] * 4)
    plant.step(6)
    reading = plant.imu()
    assert reading.linear_acceleration[0] > 0.5
    assert abs(reading.linear_acceleration[1]) < 0.1 * reading.linear_acceleration[0]
    # turn left: front Axel steers + (right faster), rear - (left faster) -> yaw rate +z
    plant.set_wheel_commands([2.5, 1.5, 1.5, 2.5])
    plant.step(RATE)
    assert plant.imu().angular_velocity[2] > 0.05
    steer = plant.joint_positions()
    assert steer['front_steer_joint'] > 0.05 and steer['rear_steer_joint'] < -0.05


def test_accelerometer_reads_the_mean_acceleration_since_its_previous_sample(make_plant):
    """An accelerometer integrates between samples: the velocity change over the interval.

    One physics step's difference would alias the contact solver's impulses.
    """
    plant = make_plant(sensors=IDEAL)
    plant.imu()
    before = plant.base_pose().linear_velocity
    plant.set_wheel_commands([2.0] * 4)
    plant.step(5)
    reading = plant.imu()
    after = plant.base_pose().linear_velocity
    rotation = quaternion_matrix(plant.base_pose().orientation_xyzw)
    mean = (after - before) / (5 / plant.physics_rate)
    expected = rotation.T @ (mean + np.array([0.0, 0.0, 9.81]))
    assert mean[0] > 0.5                     # it did speed up
    assert reading.linear_acceleration == pytest.approx(expected, abs=1e-9)
    assert plant.imu().linear_acceleration == pytest.approx(expected, abs=1e-12)  # same step


def test_gyro_reads_the_mean_body_rate_since_its_previous_sample(make_plant):
    """The rotation between two samples over their interval, as a delta-angle output."""
    plant = make_plant(sensors=IDEAL)
    plant.set_wheel_commands([2.5, 1.5, 1.5, 2.5])            # turn left
    plant.step(RATE // 2)
    plant.imu()
    before = plant.base_pose().orientation_xyzw
    plant.step(5)
    after = plant.base_pose().orientation_xyzw
    expected = rotation_between(before, after) / (5 / plant.physics_rate)
    assert expected[2] > 0.05
    assert plant.imu().angular_velocity == pytest.approx(expected, abs=1e-12)


def test_imu_white_noise_is_seeded_and_has_the_configured_spread(make_plant):
    sensors = Sensors.from_profile('ideal', imu_angular_velocity_noise=0.02,
                                   imu_linear_acceleration_noise=0.05)
    a, b, c = (make_plant(sensors=sensors, seed=s) for s in (7, 7, 8))
    ra = np.array([a.imu().angular_velocity for _ in range(2000)])
    rb = np.array([b.imu().angular_velocity for _ in range(2000)])
    rc = np.array([c.imu().angular_velocity for _ in range(2000)])
    assert np.array_equal(ra, rb)
    assert not np.array_equal(ra, rc)
    assert ra.std(axis=0) == pytest.approx([0.02] * 3, rel=0.1)
    accel = np.array([a.imu().linear_acceleration for _ in range(2000)])
    assert accel.mean(axis=0) == pytest.approx([0, 0, 9.81], abs=0.01)
    assert accel.std(axis=0) == pytest.approx([0.05] * 3, rel=0.1)


def test_a_scenario_without_sensors_gets_the_realistic_default(make_plant):
    plant = make_plant(parse_scenario({}))
    assert plant.sensors.profile == 'mems_vn100'
    assert not plant.sensors.is_ideal
    # the IMU tilts by its bias and noise: not exactly level, but within a few sigma of 0.5 deg
    q = plant.imu().orientation_xyzw
    tilt = 2 * math.asin(min(1.0, math.hypot(q[0], q[1])))
    assert 0.0 < tilt < math.radians(0.5) * 5


def test_ideal_sensors_report_the_ground_truth_exactly(make_plant):
    plant = make_plant(sensors=IDEAL)
    plant.set_wheel_commands([2.0, 1.0, 1.5, 2.5])
    plant.step(100)
    names, q, v = plant.joint_state()
    measured = plant.measured_joint_state()
    assert measured[0] == names
    assert np.array_equal(measured[1], q) and np.array_equal(measured[2], v)
    pose = plant.base_pose()
    assert np.array_equal(plant.imu().orientation_xyzw, pose.orientation_xyzw)


def test_encoders_quantise_and_wheel_speeds_are_noisy(make_plant):
    sensors = Sensors.from_profile('ideal', joint_position_resolution=0.01,
                                   wheel_position_resolution=0.001, wheel_speed_noise=0.05)
    plant = make_plant(sensors=sensors, seed=2)
    plant.set_wheel_commands([2.5, 1.5, 1.5, 2.5])  # a left turn: the steers move
    plant.step(RATE)
    names, true_q, true_v = plant.joint_state()
    speeds = []
    for _ in range(500):
        _, q, v = plant.measured_joint_state()
        speeds.append(v)
    for name, position, truth in zip(names, q, true_q):
        step = 0.01 if name in PASSIVE_JOINTS else 0.001
        assert position / step == pytest.approx(round(position / step), abs=1e-6), name
        assert abs(position - truth) <= step / 2 + 1e-12, name
    speeds = np.array(speeds)
    wheel = [names.index(n) for n in WHEEL_JOINTS]
    passive = [names.index(n) for n in PASSIVE_JOINTS]
    assert speeds[:, wheel].mean(axis=0) == pytest.approx(true_v[wheel], abs=0.01)
    assert speeds[:, wheel].std(axis=0) == pytest.approx([0.05] * 4, rel=0.15)
    assert np.all(speeds[:, passive] == true_v[passive])  # passed through


def test_changing_the_sensors_at_run_time_keeps_the_streams(make_plant):
    plant = make_plant(sensors=IDEAL, seed=1)
    assert plant.imu().angular_velocity == pytest.approx([0, 0, 0], abs=1e-4)
    plant.sensors = Sensors.from_profile('ideal', imu_angular_velocity_noise=0.5)
    samples = np.array([plant.imu().angular_velocity for _ in range(200)])
    assert samples.std() == pytest.approx(0.5, rel=0.15)
    with pytest.raises(TypeError, match='Sensors'):
        plant.sensors = {'gyro_bias': 1.0}


def run_trajectory(plant):
    """A fixed command sequence over the ramp; returns (steps, 13 + 14) state array."""
    rows = []
    for k in range(40):
        plant.set_wheel_commands([1.2 + 0.1 * math.sin(k), 1.2, 1.2, 1.2 - 0.1 * math.cos(k)])
        plant.step(12)
        pose = plant.base_pose()
        _, q, v = plant.measured_joint_state()
        imu = plant.imu()
        rows.append(np.concatenate([pose.position, pose.orientation_xyzw, pose.linear_velocity,
                                    pose.angular_velocity, q, v, imu.linear_acceleration,
                                    imu.orientation_xyzw, imu.angular_velocity]))
    return np.array(rows)


def test_two_runs_of_the_same_scenario_are_bitwise_identical(make_plant):
    scenario = ramp_scenario(x=0.8)  # the realistic default sensors: noise, biases, encoders
    first = run_trajectory(make_plant(scenario, seed=3))
    # a second plant alive at the same time in the same process must not disturb the first
    a, b = make_plant(scenario, seed=3), make_plant(scenario)
    b.set_wheel_commands([3.0, -1.0, 2.0, 0.5])
    b.step(100)
    second = run_trajectory(a)
    assert first.shape == (40, 3 + 4 + 3 + 3 + 7 + 7 + 3 + 4 + 3)
    assert np.array_equal(first, second)


@pytest.mark.parametrize('bad, message', [
    ([1.0, 2.0, 3.0], 'expected 4 values'),
    ([1.0] * 5, 'expected 4 values'),
    ([[1.0, 2.0], [3.0, 4.0]], 'expected 4 values'),
    ('fast', 'expected 4'),
    ([1.0, math.nan, 1.0, 1.0], 'finite'),
    ([1.0, 1.0, -math.inf, 1.0], 'finite'),
])
def test_malformed_wheel_commands_raise_value_error(make_plant, bad, message):
    plant = make_plant()
    plant.set_wheel_commands([1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match=message):
        plant.set_wheel_commands(bad)
    assert plant.wheel_commands.tolist() == [1.0, 2.0, 3.0, 4.0]  # unchanged


def test_joint_state_reports_all_seven_joints(make_plant):
    plant = make_plant()
    names, positions, velocities = plant.joint_state()
    assert names == list(JOINT_NAMES) == plant.joint_names
    assert positions.shape == velocities.shape == (7,)


@pytest.mark.parametrize('kwargs, message', [
    ({'physics_rate': 0.0}, 'physics_rate'),
    ({'wheel_torque_limit': -1.0}, 'wheel_torque_limit'),
    ({'joint_damping': math.nan}, 'joint_damping'),
])
def test_invalid_plant_settings_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DuAxelPlant(flat(), **kwargs)


# ----------------------------------------------------------------------------------------------
# rough ground

ROUGH = {'type': 'heightfield', 'seed': 3, 'rms_height': 0.03, 'correlation_length': 0.8,
         'extent': [1.0, 9.0, -2.0, 2.0], 'cell': 0.1}


def ray_height(plant, x, y):
    hit = p.rayTest([x, y, 2.0], [x, y, -1.0], physicsClientId=plant.client_id)[0]
    return hit[3][2]


def test_heightfield_is_where_the_field_says(make_plant):
    """Rays at grid nodes hit the generated heights (pybullet's centring undone).

    Outside the extent the flat slabs are at z = 0; the rover spawns on its wheels.
    """
    plant = make_plant(parse_scenario({'obstacles': [ROUGH]}))
    xs, ys, h = plant.heightfield
    assert h.shape == (81, 41)
    for i in range(3, len(xs) - 3, 6):
        for j in range(3, len(ys) - 3, 5):
            assert ray_height(plant, xs[i], ys[j]) == pytest.approx(h[i, j], abs=1e-6)
    assert plant.terrain_height(xs[20], ys[7]) == pytest.approx(h[20, 7], abs=1e-12)
    for x, y in ((0.5, 0.0), (9.5, 0.3), (5.0, 2.5), (5.0, -2.5), (-50.0, 30.0)):
        assert ray_height(plant, x, y) == pytest.approx(0.0, abs=1e-9)
    assert np.abs(h).max() > 0.05  # really rough (RMS 3 cm)
    assert all(c.in_contact for c in plant.wheel_contacts())


def test_heightfield_combines_with_a_ramp(make_plant):
    scenario = parse_scenario({'obstacles': [ROUGH, {
        'type': 'ramp', 'side': 'right', 'x': 4.0, 'up_length': 0.6, 'top_length': 0.8,
        'down_length': 0.6, 'height': 0.15, 'width': 0.5}]})
    plant = make_plant(scenario)
    assert ray_height(plant, 5.0, -0.5) == pytest.approx(0.15, abs=0.002)  # on the ramp top
    x, y = 5.0, 0.5  # beside it, on the field
    assert ray_height(plant, x, y) == pytest.approx(plant.terrain_height(x, y), abs=1e-6)


def test_rover_drives_across_rough_ground(make_plant):
    """Equal wheel speeds from flat ground over the 8 m field and off it again.

    The wheels keep their contact, the front Axel rolls with the ground, and the rover comes
    out the far side close to its line (open loop, so not exactly on it).
    """
    plant = make_plant(parse_scenario({'obstacles': [ROUGH]}), sensors=IDEAL)
    plant.set_wheel_commands([0.5 / R] * 4)
    rolls, airborne, on_field = [], 0, 0
    while plant.base_pose().position[0] < 10.5 and plant.time < 40.0:
        plant.step(12)
        contacts = plant.wheel_contacts()
        airborne += sum(not c.in_contact for c in contacts)
        on_field += sum(c.on_obstacle for c in contacts)
        rolls.append(plant.joint_positions()['front_roll_joint'])
    samples = len(rolls)
    pose = plant.base_pose()
    assert pose.position[0] >= 10.5  # got across (at ~0.5 m/s: ~21 s)
    assert airborne < 0.05 * 4 * samples  # wheels on the ground nearly all the time
    assert on_field > 0.5 * 4 * samples * 7.0 / 10.5  # ... and on the field while over it
    assert np.std(rolls) > 0.01  # the ground rolled the front Axel
    assert abs(pose.position[1]) < 0.5 and abs(yaw_of(plant)) < 0.2
    assert all(c.in_contact and not c.on_obstacle for c in plant.wheel_contacts())
