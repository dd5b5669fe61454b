"""The controller node's terrain model on the wire, for people to look at (RViz, Foxglove).

- ``terrain/contact_points`` (``sensor_msgs/PointCloud2``, frame ``odom_frame_id``): the
  samples of both wheel tracks, fields ``x, y, z`` (float32, m) and ``track`` (float32, 0 for
  the left track, 1 for the right);
- ``terrain/surface`` (``visualization_msgs/MarkerArray``, same frame): the ground the rover
  stands on as the model holds it: a ribbon of triangles between the two tracks, coloured by
  height, and each wheel's fitted slope as a short segment at its contact (namespaces
  ``ground`` and ``slopes``).

Both go out at ``terrain_publish_rate`` (after the command of a step where they are due, on
the node clock, stamped with that step's time). The model itself
(:class:`~duaxel_control.terrain_model.TerrainModel`) is the runtime's; this class only
converts.
"""

import math
import struct

from geometry_msgs.msg import Point
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from duaxel_control.interface import (TERRAIN_POINTS_TOPIC as POINTS_TOPIC,
                                      TERRAIN_SURFACE_TOPIC as SURFACE_TOPIC)

#: Length of the slope segment drawn at each contact, m.
SLOPE_MARK = 0.3
_FIELDS = [PointField(name=name, offset=4 * k, datatype=PointField.FLOAT32, count=1)
           for k, name in enumerate(('x', 'y', 'z', 'track'))]


def point_cloud(stamp, frame_id, tracks):
    """A ``PointCloud2`` of ``tracks`` (a list of per-track lists of ``(x, y, z)``, m)."""
    packed = bytearray()
    count = 0
    for index, track in enumerate(tracks):
        for x, y, z in track:
            packed += struct.pack('<4f', x, y, z, float(index))
            count += 1
    msg = PointCloud2(height=1, width=count, fields=_FIELDS, is_bigendian=False,
                      point_step=16, row_step=16 * count, is_dense=True)
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    msg.data = bytes(packed)
    return msg


#: Quads of the ground ribbon at most: the tracks' samples are thinned to this many, so a
#: publication's work stays bounded (it runs on the control thread, between control steps).
RIBBON_QUADS = 60
#: Colours of the height scale: each vertex takes the nearest, and the messages are shared.
_PALETTE = tuple(ColorRGBA(r=u, g=0.3 + 0.6 * u, b=1.0 - u, a=1.0)
                 for u in (k / 31 for k in range(32)))


def _colour(z, low, high):
    """Blue (low) to yellow (high), opaque: the palette's nearest colour."""
    u = 0.5 if high <= low else (z - low) / (high - low)
    return _PALETTE[min(31, max(0, round(31 * u)))]


def surface_markers(stamp, frame_id, tracks, contacts, slopes, yaw):
    """The ``MarkerArray`` of the ground ribbon and the wheels' slopes (see the module).

    ``contacts`` are the four contact points in ``odom`` (m), ``slopes`` their fitted
    ``sin(slope)``, ``yaw`` the body's heading (rad; each segment points along it). The ribbon
    joins every k-th pair of samples, k the least that leaves at most :data:`RIBBON_QUADS`
    quads, the newest pair always included.
    """
    ribbon = Marker(ns='ground', id=0, type=Marker.TRIANGLE_LIST, action=Marker.ADD)
    left, right = tracks
    pairs = min(len(left), len(right))
    heights = [z for track in tracks for _, _, z in track] or [0.0]
    low, high = min(heights), max(heights)
    # Pair the samples from the newest back: both tracks are sampled at the same spacing.
    stride = max(1, math.ceil((pairs - 1) / RIBBON_QUADS))
    kept = range(pairs - 1, -1, -stride)
    a = [_vertex(left[len(left) - pairs + i], low, high) for i in reversed(kept)]
    b = [_vertex(right[len(right) - pairs + i], low, high) for i in reversed(kept)]
    points, colors = ribbon.points, ribbon.colors
    for i in range(len(a) - 1):
        for point, colour in (a[i], b[i], a[i + 1], b[i], b[i + 1], a[i + 1]):
            points.append(point)
            colors.append(colour)
    ribbon.scale.x = ribbon.scale.y = ribbon.scale.z = 1.0
    ribbon.color.a = 1.0
    ribbon.pose.orientation.w = 1.0
    segments = Marker(ns='slopes', id=1, type=Marker.LINE_LIST, action=Marker.ADD)
    cy, sy = math.cos(yaw), math.sin(yaw)
    for (x, y, z), sine in zip(contacts, slopes):
        cosine = math.sqrt(max(0.0, 1.0 - sine * sine))
        half = SLOPE_MARK / 2
        for sign in (-1.0, 1.0):
            segments.points.append(Point(x=float(x + sign * half * cosine * cy),
                                         y=float(y + sign * half * cosine * sy),
                                         z=float(z + sign * half * sine)))
    segments.scale.x = 0.02
    segments.color = ColorRGBA(r=1.0, g=0.2, b=0.2, a=1.0)
    segments.pose.orientation.w = 1.0
    markers = MarkerArray(markers=[ribbon, segments])
    for marker in markers.markers:
        marker.header.stamp, marker.header.frame_id = stamp, frame_id
    return markers


def _vertex(sample, low, high):
    """A track sample ``(x, y, z)`` as a ``Point`` and its colour, for every triangle it is in."""
    x, y, z = sample
    return Point(x=float(x), y=float(y), z=float(z)), _colour(z, low, high)


class TerrainPublisher:
    """Publishes the runtime's terrain model on its two topics (see the module)."""

    def __init__(self, node, config):
        self._config = config             # a ControllerNodeConfig: the frame
        self._points = node.create_publisher(PointCloud2, POINTS_TOPIC, 1)
        self._surface = node.create_publisher(MarkerArray, SURFACE_TOPIC, 1)
        #: Messages published on each topic.
        self.published = 0

    def configure(self, config):
        """New node settings (the frame id applies from the next publication)."""
        self._config = config

    def publish(self, stamp, model, pose):
        """Publish ``model`` (a :class:`TerrainModel`) as it is; ``pose`` the odometry's.

        Nothing is published before the model has contact points.
        """
        tracks = model.track_points()
        if not any(tracks):
            return
        frame = self._config.odom_frame_id
        self._points.publish(point_cloud(stamp, frame, tracks))
        estimate = model.estimate
        self._surface.publish(surface_markers(stamp, frame, tracks, model.contacts,
                                              estimate.slopes, pose.yaw))
        self.published += 1
