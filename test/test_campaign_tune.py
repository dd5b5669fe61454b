"""``campaign tune``: Optuna over the training set, judged on the held-out set, resumable.

The run function is a stand-in whose final lateral offset is smallest at kp = 1.3 (no plant):
what is tested is the search, the split and the bookkeeping, not the physics.
"""

import json

import yaml

from duaxel_control.campaign.cli import main
from duaxel_control.campaign.store import read_journal

SPEC = {
    'name': 'tuning', 'seed': 2, 'seeds': 1, 'modes': ['on'], 'run_time_limit': 30,
    'tune': {'parameters': {'controller.kp': {'uniform': [0.3, 3.0]}},
             'objective': {'metric': 'final_lateral_offset_cm', 'statistic': 'p95'}},
    'cases': [{'family': 'obstacles', 'name': 'train', 'count': 3, 'base': 'flat',
               'speed': 0.3, 'duration': 20,
               'obstacles': [{'type': 'bump', 'height': [0.03, 0.08], 'length': 0.5,
                              'side': 'right'}]}],
    'held_out': [{'family': 'obstacles', 'name': 'held', 'count': 3, 'base': 'flat',
                  'speed': 0.3, 'duration': 20,
                  'obstacles': [{'type': 'bump', 'height': [0.03, 0.08], 'length': 0.5,
                                 'side': 'right'}]}],
}


def tune(tmp_path, trials, *extra):
    spec = tmp_path / 'spec.yaml'
    spec.write_text(yaml.safe_dump(SPEC))
    return main(['tune', str(spec), '--output', str(tmp_path / 'out'), '--trials', str(trials),
                 '--jobs', '2', '--quiet', '--run-function', 'campaign_fakes:figures_of_gain',
                 *extra])


def test_tuning_finds_the_better_gain_and_judges_it_on_terrain_it_never_saw(tmp_path):
    assert tune(tmp_path, 8) == 0
    summary = json.loads((tmp_path / 'out' / 'tune.json').read_text())
    best = summary['best']['values']['controller.kp']
    assert 0.3 <= best <= 3.0 and abs(best - 1.3) < abs(1.0 - 1.3)   # better than shipped 1.0
    assert summary['defaults']['controller.kp'] == 0.1    # flat.yaml's kp
    held = summary['held_out']
    assert held['runs'] == 3 and held['tuned_objective'] < held['default_objective']
    assert held['tuned_win_rate'] == 1.0
    rows = read_journal(tmp_path / 'out' / 'journal.jsonl')
    trained = {r['terrain'].split('-', 1)[1] for r in rows.values()
               if r['run_id'].startswith('trial')}
    judged = {r['terrain'].split('-', 2)[2] for r in rows.values()
              if r['run_id'].startswith('heldout')}
    assert trained == {'train-000', 'train-001', 'train-002'}
    assert judged == {'held-000', 'held-001', 'held-002'}
    text = (tmp_path / 'out' / 'tune.md').read_text()
    assert '| shipped defaults | 0.1 |' in text and '## Trials' in text


def test_a_resumed_tuning_replays_its_trials_and_runs_only_new_ones(tmp_path):
    assert tune(tmp_path, 3) == 0
    first = read_journal(tmp_path / 'out' / 'journal.jsonl')
    assert tune(tmp_path, 4, '--resume') == 0
    second = read_journal(tmp_path / 'out' / 'journal.jsonl')
    new = set(second) - set(first)
    # One more trial of 3 training runs, and the held-out runs of the (maybe new) best.
    assert {r for r in new if r.startswith('trial')} == {
        f'trial003-train-00{k}-on-s0' for k in range(3)}
    for run_id, row in first.items():
        assert second[run_id] == row
