"""Figures of the experiment: the paper's Fig. 8 layout and a top-down view of the paths.

matplotlib with the non-interactive Agg backend, so figures render on a headless rover computer
or CI machine.
"""

import math

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
from matplotlib.patches import Rectangle  # noqa: E402

STYLES = {'on': dict(color='tab:blue', label='roll compensation ON'),
          'off': dict(color='tab:red', linestyle='--', label='roll compensation OFF'),
          'steer-only': dict(color='tab:green', linestyle='-.', label='steer compensation only'),
          'scaling-only': dict(color='tab:orange', linestyle=':',
                               label='velocity scaling only'),
          'follow-on': dict(color='tab:purple', label='follower, compensation ON'),
          'follow-off': dict(color='tab:brown', linestyle='--',
                             label='follower, compensation OFF')}


def _style(mode):
    """The line style of a mode; a mode without one gets matplotlib's next colour."""
    return STYLES.get(mode, dict(label=mode))


def _deg(values):
    return [math.degrees(v) for v in values]


def plot_fig8(runs, path, title):
    """Front roll, front and rear steer, and yaw minus heading against distance (paper Fig. 8).

    ``runs`` maps a mode (``'on'``, ``'off'``, ...) to its record (``distance``, ``front_roll``,
    ``steer_front``, ``steer_rear``, ``heading_error``). Saves a PNG at ``path``.
    """
    panels = (('front_roll', 'front roll [deg]'), ('steer_front', 'front steer [deg]'),
              ('steer_rear', 'rear steer [deg]'), ('heading_error', 'yaw - heading [deg]'))
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 9), sharex=True)
    for ax, (key, label) in zip(axes, panels):
        for mode, record in runs.items():
            ax.plot(record['distance'], _deg(record[key]), **_style(mode))
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color='black', linewidth=0.6)
    axes[0].legend(loc='best')
    axes[-1].set_xlabel('distance along the path [m]')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_paths(runs, obstacles, path, title):
    """Top-down body-origin paths with the obstacles' footprints; lateral axis in cm.

    ``obstacles`` is a list of ``(x_min, x_max, y_min, y_max)`` rectangles, metres.
    """
    fig, ax = plt.subplots(figsize=(9, 4))
    for x_min, x_max, y_min, y_max in obstacles:
        ax.add_patch(Rectangle((x_min, 100 * y_min), x_max - x_min, 100 * (y_max - y_min),
                               color='tab:gray', alpha=0.3, label='obstacle footprint'))
    for mode, record in runs.items():
        ax.plot(record['x'], [100 * y for y in record['y']], **_style(mode))
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(unique.values(), unique.keys(), loc='best')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [cm]')
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_top_down(path, title, *, planned=None, truth=None, odometry=None, planar_odometry=None,
                  obstacles=()):
    """Top-down view of a run: planned path, ground truth and both odometries, metres.

    Args:
        path: PNG file to write.
        planned: the planned path's vertices ``(M, 2)`` (waypoints), or None.
        truth: ground-truth body origin ``(x, y)`` arrays, or None.
        odometry: the 3D kinematic odometry's ``(x, y)``, or None.
        planar_odometry: the planar (diff-drive) baseline's ``(x, y)``, or None.
        obstacles: ``(x_min, x_max, y_min, y_max)`` footprints to shade.

    Equal axis scales, so the geometry is not distorted (unlike :func:`plot_paths`).
    """
    fig, ax = plt.subplots(figsize=(8, 7))
    for x_min, x_max, y_min, y_max in obstacles:
        ax.add_patch(Rectangle((x_min, y_min), x_max - x_min, y_max - y_min, color='tab:gray',
                               alpha=0.3, label='obstacle footprint'))
    if planned is not None:
        xs, ys = zip(*planned)
        ax.plot(xs, ys, color='black', linestyle=':', marker='o', markersize=3,
                label='planned path')
    tracks = ((truth, dict(color='tab:blue', label='ground truth')),
              (odometry, dict(color='tab:green', linestyle='--', label='3D odometry')),
              (planar_odometry, dict(color='tab:red', linestyle='-.',
                                     label='planar odometry (baseline)')))
    for track, style in tracks:
        if track is not None:
            ax.plot(track[0], track[1], **style)
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax.legend(unique.values(), unique.keys(), loc='best')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def terrain_points(bag, topic='/terrain/contact_points'):
    """The last terrain point cloud recorded in ``bag`` (a rosbag2 directory), ``(N, 4)``.

    Columns ``x, y, z`` (m, ``odom``) and the track index (0 left, 1 right); None if the bag
    holds none.
    """
    import numpy as np
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_typestore, Stores

    store = get_typestore(Stores.ROS2_JAZZY)
    last = None
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, _, data in reader.messages(connections=connections):
            last = (connection, data)
    if last is None:
        return None
    msg = store.deserialize_cdr(last[1], last[0].msgtype)
    return np.frombuffer(bytes(msg.data), dtype='<f4').reshape(-1, 4).astype(float)


def plot_terrain(points, path, title, *, truth=None):
    """Top-down map of the terrain model's contact points, coloured by height (cm).

    ``points`` is :func:`terrain_points`' ``(N, 4)``; ``truth`` an optional ``(x, y)`` of the
    ground-truth body path, drawn over it. Equal axis scales.
    """
    fig, ax = plt.subplots(figsize=(9, 4))
    heights = 100 * (points[:, 2] - points[:, 2].min())
    shown = ax.scatter(points[:, 0], points[:, 1], c=heights, s=6, cmap='viridis',
                       label='contact points (both tracks)')
    fig.colorbar(shown, ax=ax, label='height above the lowest point [cm]')
    if truth is not None:
        ax.plot(truth[0], truth[1], color='black', linewidth=0.8, label='body path')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_xlabel('x [m] (odom)')
    ax.set_ylabel('y [m] (odom)')
    ax.legend(loc='best')
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
