"""The terrain model's markers: a ribbon of bounded size that still spans both tracks."""

import math

from builtin_interfaces.msg import Time

from duaxel_control.terrain_publisher import RIBBON_QUADS, surface_markers


def tracks_over_a_bump(samples, spacing=0.01):
    """Two tracks 1 m apart along x, a 5 cm bump under the left one at x = 1 m."""
    left = [(k * spacing, 0.5, 0.05 * math.exp(-((k * spacing - 1.0) / 0.1) ** 2))
            for k in range(samples)]
    right = [(k * spacing, -0.5, 0.0) for k in range(samples)]
    return [left, right]


def ribbon_of(tracks):
    contacts = [(0.0, 0.5, 0.0)] * 4
    markers = surface_markers(Time(), 'odom', tracks, contacts, (0.0,) * 4, 0.0)
    return markers.markers[0]


def test_a_full_track_gives_at_most_the_ribbon_quads_and_spans_it_newest_first():
    tracks = tracks_over_a_bump(300)          # 3 m of track at 1 cm: 299 quads unthinned
    ribbon = ribbon_of(tracks)
    assert len(ribbon.points) == len(ribbon.colors)
    assert 0 < len(ribbon.points) <= 6 * RIBBON_QUADS and len(ribbon.points) % 6 == 0
    xs = [p.x for p in ribbon.points]
    assert max(xs) == tracks[0][-1][0]                  # the newest pair is in
    assert min(xs) <= tracks[0][0][0] + 0.05           # within one stride of the oldest
    # The bump is still drawn: its top is the highest vertex, in the palette's top colour.
    top = max(ribbon.points, key=lambda p: p.z)
    assert top.z > 0.045 and abs(top.x - 1.0) < 0.03
    colour = ribbon.colors[ribbon.points.index(top)]
    assert (colour.r, colour.b) == (1.0, 0.0)


def test_a_short_track_keeps_every_sample():
    tracks = tracks_over_a_bump(20)
    ribbon = ribbon_of(tracks)
    assert len(ribbon.points) == 6 * 19
    assert [p.x for p in ribbon.points[:3]] == [0.0, 0.0, 0.01]


def test_no_pairs_no_ribbon():
    assert len(ribbon_of([[(0.0, 0.5, 0.0)], []]).points) == 0
