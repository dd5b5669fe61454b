"""Run functions for the tests of the campaign executors and store (no plant).

A worker calls one of these in place of the closed loop (``--run-function`` /
``function=``): the figures are a deterministic function of the run's scenario text, mode and
seed, so executors can be compared and a store checked without minutes of physics; the others
raise, hang or kill their process on chosen runs.
"""

import hashlib
import os
import time

import yaml


def _unit(text):
    return int(hashlib.sha256(text.encode()).hexdigest()[:12], 16) / 16 ** 12


def figures(request):
    """Figures that depend on the scenario, the mode (ON half of OFF) and the seed."""
    data = yaml.safe_load(request.scenario_text)
    size = sum(o.get('height', 0.0) for o in data.get('obstacles') or [])
    scale = 0.5 if request.mode == 'on' else 1.0
    noise = _unit(f'{request.scenario_text}{request.mode}{request.seed}')
    return {'final_heading_error_deg': scale * (0.01 + size + 0.01 * noise),
            'final_lateral_offset_cm': scale * (0.1 + 10 * size + noise),
            'max_lateral_offset_cm': scale * (1.0 + 20 * size + noise),
            'settled_on_flat_ground': True}


def slow_figures(request):
    """:func:`figures` after ``FAKE_RUN_SECONDS`` s (default 0.5) of wall time."""
    time.sleep(float(os.environ.get('FAKE_RUN_SECONDS', '0.5')))
    return figures(request)


def flaky(request):
    """Raises on seed 1 OFF, hangs on terrain 001 ON seed 0, kills its process on 001 OFF s0."""
    if request.seed == 1 and request.mode == 'off':
        raise ValueError(f'{request.run_id}: a run that raises')
    if '-001-on-s0' in request.run_id:
        time.sleep(3600)
    if '-001-off-s0' in request.run_id:
        os._exit(9)
    return figures(request)


def figures_of_gain(request):
    """:func:`figures` with an offset that is smallest at kp = 1.3 (for tuning tests)."""
    data = yaml.safe_load(request.scenario_text)
    kp = float((data.get('controller') or {}).get('kp', 1.0))
    result = figures(request)
    result['final_lateral_offset_cm'] = (kp - 1.3) ** 2 + 0.1 * result['final_lateral_offset_cm']
    return result
