"""The covariances ``odom`` carries: the twist's grows with slip, the pose's is consistent.

Library level: Odometry3D on synthetic motions, and the controller's runtime driving the pybullet
plant (the library loop, no ROS) with its realistic sensors, judged against the ground truth.
"""

import math

import numpy as np
import pytest

from duaxel_control.geometry import Geometry
from duaxel_control.odometry import Odometry3D, OdometryConfig

GEOMETRY = Geometry(1.2, 1.0, 0.25, 0.15)
DT = 0.02


def test_the_twist_covariance_grows_with_the_slip_residual():
    # Straight at 0.5 m/s, the four wheels agreeing; then the rear right one spinning 20 %
    # fast (a wheel on loose ground): the contact rows no longer agree and the velocity's
    # covariance grows by their misfit over its expectation, averaged over 1 s. The rates are
    # the gyro's: their errors stay its white noise, slip or not.
    config = OdometryConfig(startup_calibration=False)
    odometry = Odometry3D(GEOMETRY, config)
    for _ in range(200):
        agreeing = odometry.update(DT, (2.0,) * 4, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,) * 3)
    for _ in range(100):
        slipping = odometry.update(DT, (2.0, 2.4, 2.0, 2.0), 0.0, 0.0, 0.0, 0.0, 0.0,
                                   (0.0,) * 3)
    assert slipping.residual > 0.01 and agreeing.residual < 1e-9
    ratio = np.diag(slipping.twist_covariance) / np.diag(agreeing.twist_covariance)
    assert np.all(ratio[:3] > 10.0), ratio
    white = config.gyro_white_noise ** 2
    for state in (agreeing, slipping):
        rates = np.diag(state.twist_covariance)[3:]
        assert np.all((rates > 0.9 * white) & (rates < 2.0 * white)), rates / white


def calibrated_yaw_variances(config, seconds=(20, 60)):
    """The yaw variance after ``seconds`` of straight level driving, calibrated at start-up."""
    odometry = Odometry3D(GEOMETRY, config)
    rng = np.random.default_rng(0)
    for _ in range(501):
        odometry.update(DT, (0.0,) * 4, 0.0, 0.0, 0.0, 0.0, 0.0,
                        tuple(rng.normal(0.0, 3.1e-4, 3)), (0.0, 0.0, 9.80665))
    assert odometry.calibration.calibrated
    variances = []
    for k in range(1, round(max(seconds) / DT) + 1):
        state = odometry.update(DT, (2.0,) * 4, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,) * 3)
        if k * DT in seconds:
            variances.append(state.pose_covariance[5, 5])
    return odometry, variances


def test_the_yaw_variance_carries_the_gyro_bias_left_by_the_calibration():
    # After the start-up calibration the z bias is known to N / sqrt(n): without the tracking
    # its error turns into heading error growing with time, not with its square root as white
    # noise would.
    _, variances = calibrated_yaw_variances(OdometryConfig(gyro_bias_tracking_time=math.inf))
    bias_sigma = 3.1e-4 / math.sqrt(500)
    assert math.sqrt(variances[1]) >= bias_sigma * 60.0       # at least the bias's 60 s
    assert variances[1] / variances[0] > 6.0                  # ~t^2: 9 for 3x the time


def test_the_bias_the_wheels_measure_reaches_the_covariance():
    # The same drive with the tracking: the wheels agree, every 10 s window measures the bias
    # (step 2b) and takes its heading back, and the covariance follows: the yaw variance no
    # longer grows with t^2, the z bias variance is the tracking's own.
    odometry, tracked = calibrated_yaw_variances(OdometryConfig())
    _, untracked = calibrated_yaw_variances(OdometryConfig(gyro_bias_tracking_time=math.inf))
    assert odometry.gyro_bias.windows_accepted >= 5
    assert tracked[1] < 0.5 * untracked[1]
    assert tracked[1] / tracked[0] < 3.0
    assert odometry.state.pose_covariance[5, 5] > 0.0
    assert odometry._state_covariance[6, 6] == pytest.approx(odometry.gyro_bias.z_variance,
                                                             rel=0.05)


def nees_series(seed, scenario='rough_course'):
    """``(t, error, covariance)`` every 0.5 s of a follow run, after the calibration."""
    pytest.importorskip('pybullet')
    from duaxel_control.resources import scenario_path
    from duaxel_control.sim.modes import controller_values, follower_values
    from duaxel_control.sim.library_loop import LibraryLoop
    from duaxel_control.sim.scenario import load_scenario

    path = scenario_path(scenario)
    spec = load_scenario(path)
    controller = controller_values(spec, 'follow-on')
    rows = []
    with LibraryLoop(path, controller, seed=seed, record=False,
                     follower=follower_values(controller)) as loop:
        z0 = truth_in_odom(loop)[2]
        for k in range(round(spec.drive.duration * 50)):
            loop.run_period(follow=True)
            runtime = loop.controller
            state = runtime.odometry_state
            if state is not None and k % 25 == 0 and runtime.odometry.calibration.calibrated:
                x, y, z, yaw = truth_in_odom(loop)
                error = np.array([state.x - x, state.y - y, state.z - (z - z0),
                                  math.remainder(state.yaw - yaw, math.tau)])
                rows.append((k / 50, error, state.pose_covariance[np.ix_((0, 1, 2, 5),
                                                                          (0, 1, 2, 5))]))
            command = loop.follower.last_command
            if command is not None and command.status == 'goal_reached':
                break
    return rows


def truth_in_odom(loop):
    """The plant's ground truth in ``odom`` (the start pose): ``(x, y, z, yaw)``."""
    plant, start = loop.sim.plant, loop.scenario.start
    pose = plant.base_pose()
    dx, dy = pose.position[0] - start.x, pose.position[1] - start.y
    cos_yaw, sin_yaw = math.cos(start.yaw), math.sin(start.yaw)
    yaw = plant.roll_pitch_yaw()[2] - start.yaw
    return (cos_yaw * dx + sin_yaw * dy, -sin_yaw * dx + cos_yaw * dy, pose.position[2],
            math.remainder(yaw, math.tau))


def chi_square_quantile(dof, z):
    """Wilson-Hilferty's approximation of a chi-square quantile (``z``: normal quantile)."""
    return dof * (1 - 2 / (9 * dof) + z * math.sqrt(2 / (9 * dof))) ** 3


@pytest.fixture(scope='module')
def rough_course_runs():
    """:func:`nees_series` of rough_course followed, seeds 0-4, each run once for the module."""
    return [nees_series(seed) for seed in range(5)]


def mean_nees(runs, dims):
    """The mean over the runs of the NEES ``e' P^-1 e`` of ``dims`` at each sample time.

    Returns ``(means, low, high)``, the bounds the two-sided 95 % band of ``chi^2(n k) / n``
    for ``n`` runs of ``k`` dimensions.
    """
    samples = min(len(run) for run in runs)
    dof = len(runs) * len(dims)
    low = chi_square_quantile(dof, -1.96) / len(runs)
    high = chi_square_quantile(dof, 1.96) / len(runs)
    means = []
    for i in range(samples):
        values = []
        for run in runs:
            _, error, covariance = run[i]
            e, p = error[dims], covariance[np.ix_(dims, dims)]
            values.append(float(e @ np.linalg.solve(p, e)))
        means.append(np.mean(values))
    return np.array(means), low, high


@pytest.mark.sim
def test_the_pose_covariance_is_consistent_with_the_ground_truth_error_over_seeds(
        rough_course_runs):
    # rough_course followed on the odometry at the follower's shipped 0.3 m/s, VN-100 class
    # sensors, seeds 0-4: at each time the mean over the seeds of the NEES of (x, y, yaw) lies
    # within the two-sided 95 % bounds of chi^2(5 x 3) / 5 for most of the run, and its mean
    # over the run within them too. Measured: inside for 58 % of the samples (the rest below
    # it: the first seconds, where error and covariance both start at zero, and the
    # along-track variance of the wheels' scale error, which the simulated rover, its wheel
    # radius exact, has less of), mean NEES 1.4 against 3 (bounds 1.25-5.5), never above
    # the band by more than 12 %. Before the gyro rows' errors were its white noise and the
    # tracking's windows measured the bias in the covariance: 41 %, mean 1.17. The seeds vary
    # the sensors on one ground: on the same course's ground drawn with other seeds the wheels
    # over-count the distance by up to 0.16 % and the NEES lies above the band
    # (docs/odometry.md, "Consistency").
    means, low, high = mean_nees(rough_course_runs, [0, 1, 3])
    inside = np.mean((means >= low) & (means <= high))
    assert len(means) > 150
    assert inside >= 0.5, (inside, np.mean(means))
    assert low <= np.mean(means) <= high
    assert max(means) < 1.5 * high


@pytest.mark.sim
def test_the_yaw_variance_is_consistent_with_the_ground_truth_heading_error(rough_course_runs):
    # The yaw alone, the same runs: inside chi^2(5) / 5's band for 97 % of the run (below it
    # only in the first seconds), mean 0.39 against 1: the bias's wander, which the
    # covariance carries at the gyro's datasheet stability, was smaller on these seeds.
    means, low, high = mean_nees(rough_course_runs, [3])
    inside = np.mean((means >= low) & (means <= high))
    assert inside >= 0.9, (inside, np.mean(means))
    assert max(means) < high
