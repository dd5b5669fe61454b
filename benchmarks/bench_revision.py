"""Benchmark of the per-step library calls against another git revision of the package.

Speed changes are judged per call, on the same inputs, in one process: this checkout's
``duaxel_control`` and the one of ``--against`` (a commit, a branch; by ``git archive``, the
package imported under another name) run the same calls in alternating chunks of ``--chunk``,
so a change of the machine's load falls on both alike. Each chunk gives a median per call; the
figure is the median of the chunks' ratios, this checkout over the other (below 1: faster
here), with its quartiles. Before the timing, both run the whole input once and every result is
compared bit for bit (a speed change must not change a single float).

The calls:

- ``odometry``: :meth:`Odometry3D.update <duaxel_control.odometry.Odometry3D.update>` on
  ``bench_odometry``'s drive (start-up calibration off, as there);
- ``terrain step``: ``bench_core``'s step with the terrain model (``TerrainModel.update`` on a
  straight drive at each state's wheel speeds, then ``DuAxelController.step`` with its
  estimate), on ``bench_core``'s states; ``step`` the same step without the model.

Run: ``scripts/run.sh bench revision --against COMMIT [--chunk N] [--rounds N]``; the last
line is one JSON object.
"""

import argparse
import importlib
import io
import json
import os
import pathlib
import subprocess
import sys
import tarfile
import tempfile
import time

import numpy as np

from bench_core import GEOMETRY, TOLERANCE, trajectory
from bench_odometry import inputs as odometry_inputs

DT = 0.02
ROOT = pathlib.Path(__file__).resolve().parent.parent
#: the other revision's package name in this process
OTHER = 'duaxel_revision'


def import_revision(revision, directory):
    """``duaxel_control`` of ``revision``, imported as :data:`OTHER` (its modules, a dict)."""
    archive = subprocess.run(['git', '-C', str(ROOT), 'archive', revision, 'duaxel_control'],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(directory, filter='data')
    package = pathlib.Path(directory, OTHER)
    pathlib.Path(directory, 'duaxel_control').rename(package)
    for path in package.rglob('*.py'):
        path.write_text(path.read_text().replace('duaxel_control', OTHER))
    sys.path.insert(0, str(directory))
    return {name: importlib.import_module(f'{OTHER}.{name}')
            for name in ('controller', 'geometry', 'odometry', 'terrain_model')}


def modules_here():
    return {name: importlib.import_module(f'duaxel_control.{name}')
            for name in ('controller', 'geometry', 'odometry', 'terrain_model')}


def _geometry(modules):
    """``bench_core``'s geometry, as a ``Geometry`` of ``modules``' own."""
    return modules['geometry'].Geometry(GEOMETRY.wheelbase, GEOMETRY.wheel_separation,
                                        GEOMETRY.wheel_radius, GEOMETRY.axle_drop)


def odometry_call(modules):
    """``(update, its inputs, a function of its result to compare)`` on the odometry drive."""
    geometry = _geometry(modules)
    odometry = modules['odometry']
    estimator = odometry.Odometry3D(geometry, odometry.OdometryConfig(startup_calibration=False))

    def result(state):
        return (state.x, state.y, state.z, state.roll, state.pitch, state.yaw, state.linear,
                state.angular, state.residual, state.distance, state.gyro_bias,
                state.standing, state.pose_covariance.tobytes(),
                state.twist_covariance.tobytes())
    return estimator.update, ODOMETRY_INPUTS, result


def step_calls(modules):
    """The step without and with the terrain model (``bench_core.terrain_costs``'s)."""
    controller = modules['controller']
    geometry = _geometry(modules)
    plain = controller.DuAxelController(controller.ControllerConfig(
        geometry, newton_tolerance=TOLERANCE))
    terrain = controller.DuAxelController(controller.ControllerConfig(
        geometry, newton_tolerance=TOLERANCE))
    model = modules['terrain_model'].TerrainModel(geometry)
    x = [0.0]

    def with_terrain(linear, angular, state, dt):
        x[0] += linear * dt
        ground = model.update((x[0], 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, state.wheel_speeds,
                              dt)
        return terrain.step(linear, angular, state, dt, ground), ground

    states = [(linear, angular, controller.RoverState(*fields), DT)
              for linear, angular, fields in STATES]

    def step_result(step):
        return (step.wheel_speeds.tobytes(),) + tuple(step[1:])

    def terrain_result(output):
        step, ground = output
        return step_result(step) + tuple(ground)
    return (plain.step, states, step_result), (with_terrain, states, terrain_result)


def per_call(call, arguments):
    """Median wall time of one call over ``arguments``, microseconds."""
    clock = time.perf_counter_ns
    samples = []
    for args in arguments:
        start = clock()
        call(*args)
        samples.append(clock() - start)
    return float(np.median(samples)) / 1e3


def same_results(here, other):
    """Run both calls over their inputs once; the number of results that differ."""
    call, arguments, result = here
    other_call, other_arguments, other_result = other
    return sum(result(call(*a)) != other_result(other_call(*b))
               for a, b in zip(arguments, other_arguments))


def ratios(pairs, chunk, rounds):
    """Per pair ``(here, other)``: median per-call times (us) and the chunks' ratios.

    The calls of one group are timed as ``bench_core`` times its steps: for each chunk of the
    inputs, every call of the other revision in turn, then every call of this checkout.
    """
    times = [([], []) for _ in pairs]
    for _ in range(rounds):
        for start in range(0, len(pairs[0][0][1]), chunk):
            for side in (1, 0):
                for pair, samples in zip(pairs, times):
                    call, arguments, _ = pair[side]
                    samples[side].append(per_call(call, arguments[start:start + chunk]))
    figures = []
    for here, other in times:
        here, other = np.array(here), np.array(other)
        quotient = here / other
        figures.append({'us': round(float(np.median(here)), 2),
                        'other_us': round(float(np.median(other)), 2),
                        'ratio': round(float(np.median(quotient)), 4),
                        'ratio_q25': round(float(np.percentile(quotient, 25)), 4),
                        'ratio_q75': round(float(np.percentile(quotient, 75)), 4)})
    return figures


ODOMETRY_INPUTS = []
STATES = []


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--against', required=True, help='git revision to compare with')
    parser.add_argument('--chunk', type=int, default=500, help='calls per chunk')
    parser.add_argument('--rounds', type=int, default=5,
                        help='passes through the inputs, chunks alternating')
    parser.add_argument('--odometry-steps', type=int, default=2000,
                        help="bench_odometry's steps (its default)")
    parser.add_argument('--states', type=int, default=20000,
                        help="bench_core's states (its default)")
    args = parser.parse_args()
    ODOMETRY_INPUTS[:] = odometry_inputs(args.odometry_steps)
    # The states' fields, so that each revision builds its own RoverState.
    STATES[:] = [(linear, angular, (s.steer_rear, s.steer_front, s.front_roll, s.body_roll,
                                    s.body_pitch, s.wheel_speeds))
                 for linear, angular, s in trajectory(args.states)]
    with tempfile.TemporaryDirectory() as directory:
        other_modules = import_revision(args.against, directory)
        here_modules = modules_here()
        figures, checks = {}, {}
        # Fresh estimators for the check, others for the timing; the step without and with
        # the terrain model timed in one group, as bench_core times them.
        for names, make in ((('odometry',), lambda modules: [odometry_call(modules)]),
                            (('step', 'terrain_step'), step_calls)):
            for name, here, other in zip(names, make(here_modules), make(other_modules)):
                checks[name] = same_results(here, other)
            timed = ratios(list(zip(make(here_modules), make(other_modules))), args.chunk,
                           args.rounds)
            figures.update(zip(names, timed))
    for name, figure in figures.items():
        print(f'{name:13s} here {figure["us"]:8.2f} us, {args.against} {figure["other_us"]:8.2f}'
              f' us median: ratio {figure["ratio"]:.3f} (chunks q25 {figure["ratio_q25"]:.3f},'
              f' q75 {figure["ratio_q75"]:.3f}); results differing: {checks[name]}')
    print(json.dumps({'against': args.against, 'figures': figures, 'differing_results': checks,
                      'all_identical': not any(checks.values()),
                      'load_average_1min': os.getloadavg()[0],
                      'chunk': args.chunk, 'rounds': args.rounds}))


if __name__ == '__main__':
    main()
