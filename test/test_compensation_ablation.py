"""The compensation ablation's helpers: the terrain share, mirrored cases, the wheel order.

The terrain share (a run's end less its flat copy's) needs no plant run; the mirrored case
and the plant with its wheels' order swapped are checked on the paper's ramp.
"""

import importlib.util
import math
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from duaxel_control.resources import share_path, urdf_path
from duaxel_control.sim import world
from duaxel_control.sim.library_loop import LibraryLoop
from duaxel_control.sim.run import run_scenario
from duaxel_control.sim.urdf_geometry import urdf_geometry

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location('compensation_ablation',
                                               ROOT / 'scripts' / 'compensation_ablation.py')
ablation = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ablation)


def figures(heading_deg, lateral_cm, seed=0, settled=True):
    """One run's figures as ``compensation_ablation._run`` returns them."""
    return {'final_heading_error_deg': abs(heading_deg),
            'final_lateral_offset_cm': abs(lateral_cm),
            'final_heading_signed_deg': heading_deg, 'final_lateral_signed_cm': lateral_cm,
            'max_lateral_offset_cm': abs(lateral_cm), 'settled_on_flat_ground': settled,
            'seed': seed}


def test_a_heading_kick_on_an_arc_shifts_the_centre_by_the_same_amount_wherever_it_ends():
    # A kick dpsi moves the circle's centre by R dpsi; the end's heading error and lateral
    # offset are its components along and across the tangent there, rotating with the arc.
    radius, kick = 6.0, math.radians(0.1)
    for travelled in (0.0, 0.7, 1.6, 2.6):
        heading = math.degrees(kick * math.cos(travelled))
        lateral = 100 * radius * kick * math.sin(travelled)
        share = ablation.terrain_share(figures(0.4 + heading, -5.0 + lateral),
                                       figures(0.4, -5.0), radius)
        assert share[0] == pytest.approx(heading)
        assert share[1] == pytest.approx(lateral)
        assert share[2] == pytest.approx(100 * radius * kick)


def test_a_straight_path_has_no_centre_shift():
    assert ablation.terrain_share(figures(0.1, 2.0), figures(0.0, 0.0))[2] is None


def test_each_variant_is_compared_with_the_flat_copy_in_its_own_sensors():
    results = {'rough_arc': {'on': [figures(0.558, -3.21), figures(0.560, -3.25, seed=1)],
                             'ideal-on': [figures(0.583, -3.16)]},
               'rough_arc+flat': {'off': [figures(0.493, -5.03)],
                                  'ideal-off': [figures(0.463, -5.09)]}}
    cases = ['rough_arc', 'rough_arc+flat']
    text = ablation.share_table(results, cases, ['on', 'ideal-on'],
                                {'rough_arc': 6.0, 'rough_arc+flat': 6.0})
    rows = {line.split(' | ')[1]: line.split(' | ')[2:] for line in text.splitlines()[2:]}
    # on: +0.065 / +0.067 deg against the realistic flat copy; ideal-on: +0.120 against its own.
    assert rows['heading [deg]'][0] == '+0.066 (+0.067)'
    assert rows['heading [deg]'][1].startswith('+0.120')
    assert rows['lateral [cm]'][0] == '+1.80 (+1.82)'
    assert float(rows['centre shift [cm]'][1].strip(' |')) == pytest.approx(
        math.hypot(600 * math.radians(0.12), 1.93), abs=0.01)


def test_a_run_that_did_not_end_on_flat_ground_has_no_share():
    results = {'arc': {'on': [figures(0.1, 1.0, settled=False)]},
               'arc+flat': {'off': [figures(0.0, 0.0)]}}
    assert ablation.share_table(results, ['arc', 'arc+flat'], ['on'],
                                {'arc': 5.0, 'arc+flat': 5.0}).count('|  |') >= 1


def test_a_mirrored_course_mirrored_again_is_the_course():
    document = yaml.safe_load(share_path('config', 'scenarios', 'obstacle_course.yaml')
                              .read_text())
    mirrored = ablation.mirrored_obstacles(document)
    assert [o.get('side') for o in mirrored[:2]] == ['left', 'right']
    assert [o.get('y') for o in mirrored[6:8]] == [0.5, -0.5]
    assert ablation.mirrored_obstacles(dict(document, obstacles=mirrored)) == \
        document['obstacles']
    with pytest.raises(ValueError, match='heightfield'):
        ablation.mirrored_obstacles(yaml.safe_load(
            share_path('config', 'scenarios', 'rough_straight.yaml').read_text()))


def test_the_right_first_urdf_only_reorders_the_wheels(tmp_path):
    path = ablation.right_wheels_first(tmp_path / 'right_first.urdf')
    names = [e.get('name') for e in ET.parse(str(path)).getroot() if e.tag in ('joint', 'link')]
    shipped = [e.get('name') for e in ET.parse(str(urdf_path())).getroot()
               if e.tag in ('joint', 'link')]
    assert sorted(names) == sorted(shipped) and names != shipped
    for axel in ('rear', 'front'):
        assert names.index(f'{axel}_right_wheel') < names.index(f'{axel}_left_wheel_joint')
    assert urdf_geometry(path) == urdf_geometry()


def _ideal(name, tmp_path):
    data = yaml.safe_load(share_path('config', 'scenarios', f'{name}.yaml').read_text())
    data['sensors'] = {'profile': 'ideal'}
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.sim
def test_the_closed_loop_is_mirror_symmetric_but_for_the_physics_engines_wheel_order(
        monkeypatch, tmp_path):
    # Controller, terrain model, odometry and plant model are left/right symmetric; pybullet's
    # sequential-impulse solver is not: it takes the wheels' contacts in the URDF's order, which
    # lists the left wheels first. With the right wheels listed first, the left ramp's run is
    # the right ramp's mirror image to rounding; with the shipped order it is not, by up to
    # 6e-4 rad of heading. Over obstacle_course's 60 obstacles that order is what sets the
    # direction of ON's steady drift (docs/decisions.md). 60 s: until the rear wheels have
    # left the ramp.
    monkeypatch.setattr(world, 'urdf_path', urdf_path)
    right, left = ({mode: run_scenario(_ideal(name, tmp_path), mode, duration=60.0,
                                       loop=LibraryLoop)
                    for mode in ('on', 'off')} for name in ('ramp_right', 'ramp_left'))
    swapped = ablation.right_wheels_first(tmp_path / 'right_first.urdf')
    monkeypatch.setattr(world, 'urdf_path', lambda: swapped)
    mirrored = {mode: run_scenario(_ideal('ramp_left', tmp_path), mode, duration=60.0,
                                   loop=LibraryLoop)
                for mode in ('on', 'off')}
    for mode in ('on', 'off'):
        for key in ('heading_error', 'lateral_offset', 'steer_rear', 'steer_front',
                    'front_roll'):
            # Measured: below 1e-14 (rad, m) with the right wheels first.
            exact = np.abs(np.add(mirrored[mode][key], right[mode][key])).max()
            assert exact < 1e-9, (mode, key, exact)
        # Measured with the shipped order: 4.2e-4 (ON) and 5.8e-4 rad (OFF) at worst.
        shipped = np.abs(np.add(left[mode]['heading_error'], right[mode]['heading_error']))
        assert shipped.max() > 1e-5, mode
