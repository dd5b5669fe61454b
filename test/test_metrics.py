"""The experiment's figures on constructed records whose answers can be worked out by hand."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from duaxel_control.sim import metrics
from duaxel_control.sim.metrics import (aggregate, odom_drift_pct, odom_yaw_error_deg,
                                        odometry_metrics, path_errors, path_following_metrics,
                                        polyline_cross_track, summarise)

ORIGIN = SimpleNamespace(x=0.0, y=0.0, yaw=0.0)


def record(**columns):
    """A run record: the columns given, the rest of what summarise needs at zero."""
    n = len(next(iter(columns.values())))
    base = {key: [0.0] * n for key in ('x', 'y', 'yaw', 'heading_error', 'lateral_offset',
                                       'rear_axel_heading_error', 'front_axel_heading_error')}
    base['all_on_ground'] = [1.0] * n
    base.update({key: list(value) for key, value in columns.items()})
    return base


# ----------------------------------------------------------------------------------------------
# desired path: straight and arc


def test_straight_path_offset_is_the_distance_left_of_the_line():
    path = SimpleNamespace(type='straight', heading=math.pi / 2, radius=None)
    start = SimpleNamespace(x=1.0, y=0.0, yaw=math.pi / 2)
    heading, offset = path_errors(path, start, [0.7, 1.2], [5.0, -3.0])
    np.testing.assert_allclose(heading, math.pi / 2)
    # Driving +y from (1, 0): left is -x, so x = 0.7 is 0.3 m left, x = 1.2 is 0.2 m right.
    np.testing.assert_allclose(offset, [0.3, -0.2], atol=1e-12)


def test_arc_offset_is_radius_minus_distance_from_the_centre_and_heading_its_tangent():
    path = SimpleNamespace(type='arc', heading=None, radius=4.0)      # CCW, centre (0, 4)
    heading, offset = path_errors(path, ORIGIN, [0.0, 4.0, 0.0], [0.1, 4.0, -0.5])
    # (0, 0.1): 3.9 m from the centre, inside = left: +0.1; tangent along +x.
    # (4, 4): on the circle, a quarter turn on: heading +90 deg. (0, -0.5): 0.5 m outside.
    np.testing.assert_allclose(offset, [0.1, 0.0, -0.5], atol=1e-12)
    np.testing.assert_allclose(heading, [0.0, math.pi / 2, 0.0], atol=1e-12)
    clockwise = SimpleNamespace(type='arc', heading=None, radius=-4.0)   # centre (0, -4)
    heading, offset = path_errors(clockwise, ORIGIN, [0.0], [0.1])
    np.testing.assert_allclose(offset, [0.1], atol=1e-12)             # outside of a CW arc: left
    np.testing.assert_allclose(heading, [0.0], atol=1e-12)


def test_unknown_path_type_is_refused():
    with pytest.raises(ValueError, match='spiral'):
        path_errors(SimpleNamespace(type='spiral'), ORIGIN, [0.0], [0.0])


def test_there_is_one_eq10_axel_heading_in_the_package():
    # metrics used to carry its own copy of Eq. 10; the closed loop uses steer_compensation's.
    assert not hasattr(metrics, 'axel_ground_heading')


# ----------------------------------------------------------------------------------------------
# waypoint paths


L_PATH = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]       # east 4 m, then north 3 m (a left turn)


def test_cross_track_is_signed_distance_to_the_nearest_segment():
    x = [2.0, 2.0, 4.5, 3.0, 4.0, -1.0, 4.0]
    y = [0.3, -0.2, 1.5, 1.5, 0.0, 0.0, 4.0]
    expected = [
        0.3,     # left of the first leg
        -0.2,    # right of it
        -0.5,    # right of the second (north-bound) leg
        1.0,     # inside the corner: 1 m left of the second leg, 1.5 m from the first
        0.0,     # on the corner
        1.0,     # before the start: distance to the first point (sign of the first leg's side)
        1.0,     # past the goal: 1 m from the last point
    ]
    result = polyline_cross_track(L_PATH, x, y)
    np.testing.assert_allclose(np.abs(result), np.abs(expected), atol=1e-12)
    np.testing.assert_array_equal(np.sign(result[:4]), np.sign(expected[:4]))


def test_cross_track_refuses_a_degenerate_polyline():
    with pytest.raises(ValueError, match='repeated'):
        polyline_cross_track([[0, 0], [0, 0], [1, 0]], [0.0], [0.0])
    with pytest.raises(ValueError, match='M >= 2'):
        polyline_cross_track([[0, 0]], [0.0], [0.0])


def test_path_following_figures_by_hand():
    # Along the L path: 0, +3 cm, -4 cm off, ending 5 cm from the goal (3 cm east, 4 cm south).
    x = [0.0, 2.0, 4.04, 4.03]
    y = [0.0, 0.03, 1.5, 2.96]
    figures = path_following_metrics(L_PATH, x, y)
    rms = math.sqrt((0.0 + 3 ** 2 + 4 ** 2 + 3 ** 2) / 4)
    assert figures['cross_track_rms_cm'] == pytest.approx(rms, abs=1e-9)
    assert figures['cross_track_max_cm'] == pytest.approx(4.0, abs=1e-9)
    assert figures['final_position_error_cm'] == pytest.approx(5.0, abs=1e-9)


# ----------------------------------------------------------------------------------------------
# odometry


@pytest.mark.parametrize('slope_deg', [10.0, 20.0])
def test_planar_odometry_on_a_uniform_slope_drifts_by_one_minus_cos(slope_deg):
    theta = math.radians(slope_deg)
    s = np.linspace(0.0, 10.0, 101)                                  # distance along the slope
    truth = np.column_stack([s * math.cos(theta), np.zeros_like(s), s * math.sin(theta)])
    planar = np.column_stack([s, np.zeros_like(s)])                  # counts s as horizontal
    assert odom_drift_pct(truth.copy(), truth) == pytest.approx(0.0, abs=1e-12)
    # 1.5 % at 10 deg, 6 % at 20 deg (issue text): 100 (1 - cos theta).
    assert odom_drift_pct(planar, truth) == pytest.approx(100 * (1 - math.cos(theta)), rel=1e-9)


def test_odometry_drift_is_final_error_over_distance_travelled():
    truth = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])  # 3 m travelled
    estimate = truth + [[0, 0, 0], [0.5, 0, 0], [0, 0, 0], [0.03, 0.0, 0.0]]
    # Only the final error counts (3 cm over 3 m), not the 50 cm on the way.
    assert odom_drift_pct(estimate, truth) == pytest.approx(1.0, abs=1e-9)
    assert math.isnan(odom_drift_pct(np.zeros((3, 3)), np.zeros((3, 3))))
    with pytest.raises(ValueError, match='equal length'):
        odom_drift_pct(np.zeros((2, 3)), np.zeros((3, 3)))


def test_yaw_error_is_final_and_wrapped():
    assert odom_yaw_error_deg([0.0, 0.1], [0.0, 0.0]) == pytest.approx(math.degrees(0.1))
    # +179 deg against -179 deg is 2 deg apart, not 358.
    assert odom_yaw_error_deg([math.radians(179.0)], [math.radians(-179.0)]) == pytest.approx(2.0)


def test_odometry_figures_come_from_the_record_columns_when_present():
    truth = dict(x=[0.0, 4.0], y=[0.0, 0.0], z=[0.0, 3.0], yaw=[0.0, 0.2])   # 5 m travelled
    assert odometry_metrics(truth) == {}
    full = dict(truth, odom_x=[0.0, 4.0], odom_y=[0.0, 0.05], odom_z=[0.0, 3.0],
                odom_yaw=[0.0, 0.21], planar_odom_x=[0.0, 5.0], planar_odom_y=[0.0, 0.0])
    figures = odometry_metrics(full)
    assert figures['odom_drift_pct'] == pytest.approx(1.0)                # 5 cm / 5 m
    assert figures['planar_odom_drift_pct'] == pytest.approx(20.0)        # 1 m / 5 m
    assert figures['odom_yaw_error_deg'] == pytest.approx(math.degrees(0.01))


# ----------------------------------------------------------------------------------------------
# summary and seeds


def test_summary_takes_final_values_and_the_largest_offset():
    run = record(heading_error=[0.0, math.radians(-2.0), math.radians(0.5)],
                 lateral_offset=[0.0, -0.08, 0.03],
                 rear_axel_heading_error=[0.0, 0.0, math.radians(-0.3)],
                 front_axel_heading_error=[0.0, 0.0, math.radians(0.2)])
    summary = summarise(run)
    assert summary == pytest.approx({
        'final_heading_error_deg': 0.5, 'max_lateral_offset_cm': 8.0,
        'final_lateral_offset_cm': 3.0, 'final_steer_misalignment_deg': 0.3,
        'settled_on_flat_ground': True})


def test_summary_is_nan_when_the_run_ends_on_an_obstacle():
    run = record(lateral_offset=[0.0, 0.02], all_on_ground=[1.0, 0.0])
    summary = summarise(run)
    assert summary['settled_on_flat_ground'] is False
    assert math.isnan(summary['final_heading_error_deg'])
    assert math.isnan(summary['final_lateral_offset_cm'])
    assert summary['max_lateral_offset_cm'] == pytest.approx(2.0)          # still known


def test_summary_adds_path_following_figures_for_a_waypoint_path():
    run = record(x=[0.0, 2.0, 4.0], y=[0.0, -0.02, 0.0])
    summary = summarise(run, waypoints=[[0.0, 0.0], [4.0, 0.0]])
    assert summary['cross_track_max_cm'] == pytest.approx(2.0)
    assert summary['final_position_error_cm'] == pytest.approx(0.0)
    assert 'cross_track_rms_cm' not in summarise(run)


def test_path_following_figures_leave_out_the_standstill_before_the_follower_drove():
    run = record(x=[0.0, 0.0, 0.0, 2.0, 4.0], y=[0.0, 0.0, 0.0, 0.03, 0.0])
    standing = summarise(dict(run), waypoints=[[0.0, 0.0], [4.0, 0.0]])
    run['follow_start'] = 2
    driving = summarise(run, waypoints=[[0.0, 0.0], [4.0, 0.0]])
    assert standing['cross_track_rms_cm'] == pytest.approx(3.0 / math.sqrt(5))
    assert driving['cross_track_rms_cm'] == pytest.approx(3.0 / math.sqrt(3))
    assert driving['cross_track_max_cm'] == pytest.approx(3.0)


def test_aggregate_gives_mean_worst_and_every_seed():
    seeds = [{'final_heading_error_deg': 0.1, 'final_lateral_offset_cm': 2.0,
              'settled_on_flat_ground': True},
             {'final_heading_error_deg': 0.3, 'final_lateral_offset_cm': 1.0,
              'settled_on_flat_ground': True}]
    out = aggregate(seeds)
    assert out['final_heading_error_deg'] == pytest.approx(0.2)
    assert out['final_heading_error_deg_worst'] == pytest.approx(0.3)
    assert out['final_lateral_offset_cm'] == pytest.approx(1.5)
    assert out['final_lateral_offset_cm_worst'] == pytest.approx(2.0)
    assert out['settled_on_flat_ground'] is True
    assert out['per_seed'] == seeds
    unsettled = aggregate([dict(seeds[0], final_heading_error_deg=math.nan,
                                settled_on_flat_ground=False), seeds[1]])
    assert math.isnan(unsettled['final_heading_error_deg_worst'])
    assert unsettled['settled_on_flat_ground'] is False
    with pytest.raises(ValueError):
        aggregate([])


def test_top_down_plot_writes_a_png(tmp_path):
    from duaxel_control.sim.plots import plot_top_down

    out = tmp_path / 'top.png'
    plot_top_down(out, 'test', planned=L_PATH, truth=([0, 4, 4], [0, 0.1, 3]),
                  odometry=([0, 4.1, 4.1], [0, 0.1, 3.1]), planar_odometry=None,
                  obstacles=[(1.0, 2.0, -0.5, 0.5)])
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_waypoint_path_gives_the_closest_segment_heading_and_the_signed_offset():
    from types import SimpleNamespace

    path = SimpleNamespace(type='waypoints', points=[[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    heading, offset = path_errors(path, None, np.array([2.0, 4.3]), np.array([0.1, 2.0]))
    assert heading.tolist() == pytest.approx([0.0, math.pi / 2])
    assert offset.tolist() == pytest.approx([0.1, -0.3])      # left of the first, right of the 2nd


def test_the_horizontal_drift_leaves_the_height_out():
    truth = dict(x=[0.0, 5.0], y=[0.0, 0.0], z=[0.0, 0.0], yaw=[0.0, 0.0])
    full = dict(truth, odom_x=[0.0, 5.03], odom_y=[0.0, 0.04], odom_z=[0.0, 0.3],
                odom_yaw=[0.0, 0.0])
    figures = odometry_metrics(full)
    assert figures['odom_horizontal_drift_pct'] == pytest.approx(1.0)    # 5 cm of 5 m
    assert figures['odom_drift_pct'] == pytest.approx(100 * math.hypot(0.05, 0.3) / 5)
