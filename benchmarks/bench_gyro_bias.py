"""The 3D odometry's heading over a long obstacle course: the wandering gyro bias, tracked or not.

    scripts/run.sh bench gyro_bias [--seconds 600] [--scenario obstacle_course] [--seed 0]

The library controller drives the pybullet plant over ``--scenario`` (default
``obstacle_course``: alternating one-sided obstacles, a VN-100 class gyro whose bias wanders
with a 300 s correlation time) for ``--seconds`` of simulated time, open loop from the start
(no start-up calibration); two :class:`~duaxel_control.odometry.Odometry3D` run on the
encoders and the IMU: one with step 2b's z bias tracking (the default
``gyro_bias_tracking_time``), one without. Printed: the distance, both final yaw errors
against the ground truth, their ratio, the plant's own final gyro bias and the tracked
estimate; the last line is one JSON object. This is a figure, not a timing: it takes minutes
of wall time (the tests replay a shorter recording with an injected bias instead).
"""

import argparse
import json
import math
from pathlib import Path
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))   # the tests' ROS-free loop (test/library_rig.py)

from library_rig import LibraryLoop  # noqa: E402  (after the path)

from duaxel_control.odometry import Odometry3D, OdometryConfig  # noqa: E402
from duaxel_control.resources import scenario_path  # noqa: E402
from duaxel_control.sim.plant import DuAxelPlant  # noqa: E402
from duaxel_control.sim.scenario import load_scenario  # noqa: E402


def run(scenario_name='obstacle_course', seconds=600.0, seed=0):
    """The run's figures as a dict (angles in degrees, distance in metres)."""
    scenario = load_scenario(scenario_path(scenario_name))
    start = time.perf_counter()
    with DuAxelPlant(scenario, seed=seed) as plant:
        loop = LibraryLoop(plant, (scenario.controller or {}).get('kp', 0.1), measured=True)
        tracked = Odometry3D(plant.geometry)
        gyro_only = Odometry3D(plant.geometry,
                               OdometryConfig(gyro_bias_tracking_time=math.inf))
        for _ in range(round(seconds / loop.dt)):
            reading = loop.read()
            with_wheels = tracked.update(*reading.odometry_args())
            plain = gyro_only.update(*reading.odometry_args())
            loop.drive(scenario.drive.linear, scenario.drive.angular, reading)
        true_yaw = plant.roll_pitch_yaw()[2]
        true_bias = plant.sensor_model.biases(plant.time)['gyro'][2]
    error = math.degrees(abs(math.remainder(with_wheels.yaw - true_yaw, math.tau)))
    drift = math.degrees(abs(math.remainder(plain.yaw - true_yaw, math.tau)))
    return {'scenario': scenario_name, 'seconds': seconds, 'seed': seed,
            'distance_m': with_wheels.distance, 'yaw_error_tracked_deg': error,
            'yaw_error_gyro_only_deg': drift, 'tracked_over_gyro_only': error / drift,
            'gyro_bias_z_true': float(true_bias), 'gyro_bias_z_tracked': with_wheels.gyro_bias[2],
            'wall_s': time.perf_counter() - start}


def main(argv=None):
    """Run once and print the figures; the last line is JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=600.0, help='simulated seconds (600)')
    parser.add_argument('--scenario', default='obstacle_course', help='shipped scenario name')
    parser.add_argument('--seed', type=int, default=0, help='the plant noise seed (0)')
    args = parser.parse_args(argv)
    figures = run(args.scenario, args.seconds, args.seed)
    print(f"{figures['scenario']}, {figures['seconds']:g} s, seed {figures['seed']}: "
          f"{figures['distance_m']:.1f} m")
    print(f"final yaw error, z bias tracked (step 2b): "
          f"{figures['yaw_error_tracked_deg']:.3f} deg")
    print(f"final yaw error, gyro only: {figures['yaw_error_gyro_only_deg']:.3f} deg")
    print(f"ratio tracked / gyro only: {figures['tracked_over_gyro_only']:.2f}")
    print(f"gyro z bias at the end: true {figures['gyro_bias_z_true']:.2e} rad/s, tracked "
          f"{figures['gyro_bias_z_tracked']:.2e} rad/s")
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
