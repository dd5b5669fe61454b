"""Benchmark of the core library: one full controller step, and the batch path.

Compares, in one run, the package's implementation (closed-form contact points, analytic
Jacobian, scalar hot path, vectorised batch) with a straightforward baseline written for the
comparison: contact points by generic 4x4 DH products (Eqs. 5-8 literally), Alg. 1 with the
explicit heading rotation and a central finite-difference Jacobian. Both solve the same states to
the same tolerance, with the same warm start. Figures are printed as ratios to the baseline; the
last line is one JSON object.

The 3D odometry's update (:class:`~duaxel_control.odometry.Odometry3D`, Alg. 2 slope correction
on) is timed the same way on ``bench_odometry``'s drive, against that script's naive numpy
``lstsq`` version of the same estimator, whose trajectory it must match.

The terrain model's share of a step (``ground_reference: terrain``: the runtime updates the
:class:`~duaxel_control.terrain_model.TerrainModel` and hands its estimate to the step) is the
step with it over the step without it, timed on the same states in alternating chunks, so a
change of the machine's load falls on both alike.

Run: ``scripts/run.sh bench core [--states N] [--batch N] [--odometry-steps N]``.
"""

import argparse
import json
import math
import os
import time

from bench_goals import Goal, judge, print_verdicts
import numpy as np

from duaxel_control.control_law import (feedforward_angular, nominal_steer,
                                        saturate_wheel_speeds, wheel_commands)
from duaxel_control.controller import ControllerConfig, DuAxelController, RoverState
from duaxel_control.geometry import Geometry
from duaxel_control.kinematics import contact_points, contact_points_dh
from duaxel_control.steer_compensation import compensated_steer_batch, steer_error_literal
from duaxel_control.terrain_model import TerrainModel
from duaxel_control.velocity_scaling import VelocityScaler

from bench_odometry import agreement, inputs as odometry_inputs, median_time, NaiveOdometry
from duaxel_control.odometry import Odometry3D, OdometryConfig

GEOMETRY = Geometry(wheelbase=1.2, wheel_separation=1.0, wheel_radius=0.25, axle_drop=0.15)
TOLERANCE = 1e-10
DT = 0.02



#: The ratio goals (docs/performance.md) and the step's time budgets (a 50 Hz period on a rover
#: computer several times slower than this machine).
GOALS = [
    Goal('step_speedup_median', '>=', 300, 'controller step vs the 4x4-DH finite differences',
         'x'),
    Goal('odometry_speedup', '>=', 50, '3D odometry update vs the naive lstsq version', 'x'),
    Goal('batch_states_per_s', '>=', 1e5, 'batch contact points + Alg. 1, states/s'),
    Goal('step_median_us', '<=', 50, 'controller step, median', ' us'),
    Goal('step_with_terrain_median_us', '<=', 50, 'controller step with the terrain model',
         ' us'),
    Goal('odometry_update_median_us', '<=', 30, '3D odometry update, median', ' us'),
]

def trajectory(n, seed=0):
    """A drive over rough ground: smooth roll/pitch/front roll and a slowly varying command.

    ``(linear, angular, RoverState)`` per step.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    roll = 0.15 * np.sin(0.31 * t) + 0.01 * rng.standard_normal(n)
    pitch = 0.1 * np.sin(0.17 * t + 1.0) + 0.01 * rng.standard_normal(n)
    front_roll = 0.3 * np.sin(0.23 * t + 2.0) + 0.01 * rng.standard_normal(n)
    linear = 0.1 + 0.05 * np.sin(0.05 * t)
    angular = 0.05 * np.sin(0.07 * t)
    steer = 0.3 * np.sin(0.07 * t)[:, None] * [-1, 1] + 0.02 * rng.standard_normal((n, 2))
    speeds = 0.4 + 0.01 * rng.standard_normal((n, 4))
    # Python floats, as the runtime hands the library its checked readings (numpy scalars
    # would make every scalar operation of the hot path several times slower).
    return [(float(linear[i]), float(angular[i]),
             RoverState(float(steer[i, 0]), float(steer[i, 1]), float(front_roll[i]),
                        float(roll[i]), float(pitch[i]), tuple(speeds[i].tolist())))
            for i in range(n)]


def finite_difference_newton(roll, pitch, front_roll, nominal, initial, max_iterations=10,
                             h=1e-7):
    """Alg. 1 with the literal error and a central-difference Jacobian; works on (N, 2) too."""
    steer = np.array(initial, dtype=float)
    for _ in range(max_iterations + 1):
        error, _ = steer_error_literal(GEOMETRY, roll, pitch, front_roll, steer, nominal)
        if np.max(np.abs(error)) < TOLERANCE:
            break
        jacobian = np.empty(error.shape + (2,))
        for j in range(2):
            step = np.zeros(2)
            step[j] = h
            e_up, _ = steer_error_literal(GEOMETRY, roll, pitch, front_roll, steer + step, nominal)
            e_down, _ = steer_error_literal(GEOMETRY, roll, pitch, front_roll, steer - step,
                                            nominal)
            jacobian[..., j] = (e_up - e_down) / (2 * h)
        steer = steer - np.linalg.solve(jacobian, error[..., None])[..., 0]
    return steer


class BaselineController:
    """The same step as DuAxelController, written the straightforward way."""

    def __init__(self):
        self.scaler = VelocityScaler(GEOMETRY.wheel_radius)
        self.correction = np.zeros(2)

    def step(self, linear, angular, state, dt):
        nominal, _ = nominal_steer(linear, angular, GEOMETRY.wheelbase, 0.785)
        nominal = np.array(nominal)
        points = contact_points_dh(GEOMETRY, state.body_roll, state.body_pitch, 0.0,
                                   state.steer_rear, state.steer_front, state.front_roll)
        scales = self.scaler.update(points[:, 2], state.wheel_speeds, dt)
        target = finite_difference_newton(state.body_roll, state.body_pitch, state.front_roll,
                                          nominal, nominal + self.correction)
        self.correction = target - nominal
        measured = (state.steer_rear, state.steer_front)
        turn = feedforward_angular(linear, angular, target, measured, GEOMETRY.wheelbase, 0.785)
        speeds = wheel_commands(linear, turn, target, measured, GEOMETRY, 0.1, scales)
        return saturate_wheel_speeds(speeds, 10.0)[0]


def time_steps(step, states, warmup=200):
    """Per-call wall time of ``step`` over ``states``, microseconds."""
    for linear, angular, state in states[:warmup]:
        step(linear, angular, state, DT)
    samples = np.empty(len(states))
    clock = time.perf_counter_ns
    for i, (linear, angular, state) in enumerate(states):
        start = clock()
        step(linear, angular, state, DT)
        samples[i] = (clock() - start) / 1e3
    return float(np.median(samples)), float(np.percentile(samples, 99))


def terrain_costs(states, chunk=500):
    """Median step (us) without and with the terrain model, chunks alternating.

    The model is fed a straight drive at each state's speed (its tracks then anchor every
    step, the path a rover on the move takes), the step the trajectory's states.
    """
    plain = DuAxelController(ControllerConfig(GEOMETRY, newton_tolerance=TOLERANCE))
    terrain = DuAxelController(ControllerConfig(GEOMETRY, newton_tolerance=TOLERANCE))
    model = TerrainModel(GEOMETRY)
    x = [0.0]

    def with_terrain(linear, angular, state, dt):
        x[0] += linear * dt
        ground = model.update((x[0], 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, state.wheel_speeds,
                              dt)
        return terrain.step(linear, angular, state, dt, ground)

    without, with_model = [], []
    for start in range(0, len(states), chunk):
        part = states[start:start + chunk]
        without.append(time_steps(plain.step, part, warmup=20)[0])
        with_model.append(time_steps(with_terrain, part, warmup=20)[0])
    return float(np.median(without)), float(np.median(with_model)), model.estimate.valid


def batch_inputs(n, seed=1):
    rng = np.random.default_rng(seed)
    roll, pitch = rng.uniform(-0.3, 0.3, (2, n))
    front_roll = rng.uniform(-0.4, 0.4, n)
    nominal = rng.uniform(-0.6, 0.6, n)[:, None] * [-1, 1]
    steer = nominal + 0.05 * rng.standard_normal((n, 2))
    return roll, pitch, front_roll, nominal, steer


def batch_rate(solve, n, repeats=3):
    """Best-of-``repeats`` throughput of ``solve`` on n states, states per second."""
    inputs = batch_inputs(n)
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        solve(*inputs)
        best = min(best, time.perf_counter() - start)
    return n / best


def ours_batch(roll, pitch, front_roll, nominal, steer):
    contact_points(GEOMETRY, roll, pitch, 0.0, steer[:, 0], steer[:, 1], front_roll)
    return compensated_steer_batch(GEOMETRY, roll, pitch, front_roll, nominal,
                                   tolerance=TOLERANCE)


def baseline_batch(roll, pitch, front_roll, nominal, steer):
    contact_points_dh(GEOMETRY, roll, pitch, 0.0, steer[:, 0], steer[:, 1], front_roll)
    return finite_difference_newton(roll, pitch, front_roll, nominal, nominal)


def odometry_figures(steps, repeat=5):
    """Median update of Odometry3D and of the naive baseline (us), and their agreement."""
    samples = odometry_inputs(steps)
    config = OdometryConfig()
    check = agreement(Odometry3D(GEOMETRY, config), NaiveOdometry(GEOMETRY, config), samples)
    ours = median_time(Odometry3D(GEOMETRY, config).update, samples, repeat) * 1e6
    naive = median_time(NaiveOdometry(GEOMETRY, config).update, samples, 1) * 1e6
    return ours, naive, check


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--states', type=int, default=20000, help='single-step samples')
    parser.add_argument('--batch', type=int, default=100000, help='states in one batch')
    parser.add_argument('--odometry-steps', type=int, default=2000,
                        help='odometry updates per pass')
    args = parser.parse_args()

    states = trajectory(args.states)
    ours = DuAxelController(ControllerConfig(GEOMETRY, newton_tolerance=TOLERANCE))
    ours_median, ours_p99 = time_steps(ours.step, states)
    base_median, base_p99 = time_steps(BaselineController().step, states[:max(2000, 1)])
    ours_rate = batch_rate(ours_batch, args.batch)
    base_rate = batch_rate(baseline_batch, args.batch)

    odometry_median, naive_odometry_median, (pose_agreement, _, _) = odometry_figures(
        args.odometry_steps)
    plain_median, terrain_median, terrain_valid = terrain_costs(states)

    # The same answer, or the comparison means nothing.
    check = batch_inputs(2000)
    agree = np.max(np.abs(ours_batch(*check).steer - baseline_batch(*check)))

    figures = {
        'step_median_us': round(ours_median, 2), 'step_p99_us': round(ours_p99, 2),
        'baseline_step_median_us': round(base_median, 2),
        'baseline_step_p99_us': round(base_p99, 2),
        'step_speedup_median': round(base_median / ours_median, 2),
        'batch_states_per_s': round(ours_rate), 'baseline_batch_states_per_s': round(base_rate),
        'batch_speedup': round(ours_rate / base_rate, 2),
        'max_steer_difference_rad': float(agree),
        'odometry_update_median_us': round(odometry_median, 2),
        'naive_odometry_update_median_us': round(naive_odometry_median, 2),
        'odometry_speedup': round(naive_odometry_median / odometry_median, 2),
        'odometry_pose_agreement': pose_agreement,
        'step_without_terrain_median_us': round(plain_median, 2),
        'step_with_terrain_median_us': round(terrain_median, 2),
        'terrain_step_ratio': round(terrain_median / plain_median, 3),
        'terrain_model_valid': terrain_valid,
        # runnable processes over the last minute: the times need it on a shared machine
        'load_average_1min': os.getloadavg()[0],
    }
    print(f'single controller step   ours {ours_median:8.1f} us median {ours_p99:8.1f} us p99')
    print(f'                     baseline {base_median:8.1f} us median {base_p99:8.1f} us p99'
          f'   -> {base_median / ours_median:.1f}x faster')
    print(f'batch (contact points + Alg. 1)   ours {ours_rate:12,.0f} states/s, baseline '
          f'{base_rate:12,.0f} states/s -> {ours_rate / base_rate:.1f}x')
    print(f'3D odometry update       ours {odometry_median:8.1f} us median, naive lstsq '
          f'{naive_odometry_median:8.1f} us -> {naive_odometry_median / odometry_median:.1f}x '
          f'(trajectories agree to {pose_agreement:.1e} m/rad)')
    print(f'terrain model            step with it {terrain_median:8.1f} us median, without '
          f'{plain_median:8.1f} us -> x{terrain_median / plain_median:.2f} '
          f'(alternating chunks; estimate valid at the end: {terrain_valid})')
    figures['goals'], figures['goals_met'] = judge(figures, GOALS)
    print(f'solutions agree to {agree:.1e} rad')
    print_verdicts(figures['goals'], GOALS)
    print(f'goals {"met" if figures["goals_met"] else "NOT met"} (load average '
          f'{figures["load_average_1min"]:.2f})')
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
