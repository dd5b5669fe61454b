"""Obstacle meshes for the plant: ramp and bump vertices, the triangles of an extruded outline.

numpy only (no pybullet): ``world.py`` hands the vertices to pybullet, which takes their convex
hull as the collision shape; the triangles are for the GUI's visual shape. Frames and units:
the obstacle's own frame (x along its direction, y across, z up), metres.
"""

import math

import numpy as np


def ramp_vertices(up_length, top_length, down_length, height, width):
    """Vertices (8, 3) of a ramp's convex hull in its own frame (x from the up-slope's start).

    >>> ramp_vertices(0.5, 1.0, 0.5, 0.1, 0.4)[:4].tolist()
    [[0.0, -0.2, 0.0], [0.5, -0.2, 0.1], [1.5, -0.2, 0.1], [2.0, -0.2, 0.0]]
    """
    profile = [(0.0, 0.0), (up_length, height), (up_length + top_length, height),
               (up_length + top_length + down_length, 0.0)]
    return np.array([(px, sy, pz) for sy in (-width / 2, width / 2) for px, pz in profile])


def bump_vertices(length, height, width, n=17):
    """Vertices (2n, 3) of a bump: a circular segment (chord ``length``, rise ``height``) in x-z.

    The arc through (-length/2, 0), (0, height), (length/2, 0) is sampled at ``n`` points and
    extruded along y by ``width``, centred on the origin.

    >>> v = bump_vertices(0.6, 0.1, 0.5, n=3)
    >>> np.round(v[:3], 9).tolist()
    [[-0.3, -0.25, 0.0], [0.0, -0.25, 0.1], [0.3, -0.25, 0.0]]
    """
    radius = (length ** 2 / 4 + height ** 2) / (2 * height)
    half_angle = math.asin(min(1.0, (length / 2) / radius))
    angles = np.linspace(-half_angle, half_angle, n)
    xs = radius * np.sin(angles)
    zs = np.maximum(radius * np.cos(angles) - (radius - height), 0.0)
    return np.array([(px, sy, pz) for sy in (-width / 2, width / 2) for px, pz in zip(xs, zs)])


def prism_indices(n):
    """Triangle indices of an extruded convex polygon.

    Vertices ``0..n-1`` are one face and ``n..2n-1`` the other (as :func:`ramp_vertices` and
    :func:`bump_vertices` lay them out).

    >>> len(prism_indices(4)) // 3  # 2 caps of 2 triangles, 4 sides of 2
    12
    """
    indices = []
    for i in range(1, n - 1):
        indices += [0, i + 1, i, n, n + i, n + i + 1]
    for i in range(n):
        k = (i + 1) % n
        indices += [i, k, n + k, i, n + k, n + i]
    return indices
