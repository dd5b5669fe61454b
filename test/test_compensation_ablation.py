"""The compensation ablation's terrain share: a run's end less its flat copy's (no plant run)."""

import importlib.util
import math
from pathlib import Path

import pytest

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
