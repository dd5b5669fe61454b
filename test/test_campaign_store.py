"""Campaign executors, results store and report, on run functions that need no plant.

The workers here are real processes with real time limits and kills; only the run function is
a stand-in (``campaign_fakes``), so each campaign takes seconds. The closed loop's own runs are
in ``test_campaign_runs.py``.
"""

import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest
import yaml

from duaxel_control.campaign.campaign import run_campaign
from duaxel_control.campaign.cli import main
from duaxel_control.campaign.executors import LocalExecutor
from duaxel_control.campaign.plan import plan_runs
from duaxel_control.campaign.spec import parse_spec
from duaxel_control.campaign.store import read_journal, ResultStore, StoreError
from duaxel_control.campaign.worker import lease_domain
from duaxel_control.sim.domains import worker_domains

ROOT = Path(__file__).resolve().parents[1]
SPEC = {
    'name': 'fake', 'seed': 5, 'seeds': 2, 'modes': ['on', 'off'], 'run_time_limit': 3,
    'cases': [
        {'family': 'obstacles', 'name': 'bumps', 'count': 3, 'base': 'flat', 'speed': 0.3,
         'duration': 20, 'obstacles': [{'type': 'bump', 'height': [0.03, 0.08],
                                        'length': 0.5, 'side': {'choice': ['right', 'left']}}]},
        {'scenario': 'ramp_right'},
    ],
}
#: Every column DESIGN's contract names, and the campaign's own.
COLUMNS = ('campaign', 'spec_hash', 'run_id', 'case', 'family', 'mode', 'seed', 'status',
           'error', 'wall_s', 'cpu_s', 'terrain', 'member', 'node', 'scenario')


def spec_file(tmp_path, **changes):
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump({**SPEC, **changes}))
    return path


def domains():
    """The worker domains of this test session: its ROS_DOMAIN_ID + 1, + 2, ..."""
    return worker_domains(6)


def test_every_run_is_recorded_with_the_contract_columns(tmp_path):
    spec = parse_spec({**SPEC, 'run_time_limit': 30})
    counts = run_campaign(spec, tmp_path, LocalExecutor(2, function='campaign_fakes:figures'),
                          show_progress=False)
    assert counts == {'ok': 16, 'failed': 0, 'timeout': 0, 'skipped': 0}
    rows = pq.read_table(tmp_path / 'runs.parquet').to_pylist()
    assert [r['run_id'] for r in rows] == [r.run_id for r in plan_runs(spec)]  # plan order
    for name in COLUMNS + ('obstacles[0].height', 'obstacles[0].side',
                           'final_lateral_offset_cm', 'settled_on_flat_ground'):
        assert name in rows[0], name
    assert {r['status'] for r in rows} == {'ok'} and {r['campaign'] for r in rows} == {'fake'}
    assert all(Path(tmp_path, r['scenario']).is_file() for r in rows)
    # Two workers, each in a domain of its own.
    assert len({r['domain'] for r in rows}) == 2


def test_a_run_that_raises_hangs_or_dies_is_recorded_and_the_campaign_completes(tmp_path):
    spec = parse_spec(SPEC)
    start = time.monotonic()
    counts = run_campaign(spec, tmp_path, LocalExecutor(2, function='campaign_fakes:flaky'),
                          show_progress=False)
    wall = time.monotonic() - start
    rows = {r['run_id']: r for r in pq.read_table(tmp_path / 'runs.parquet').to_pylist()}
    assert len(rows) == 16
    hung = rows['bumps-001-on-s0']
    assert hung['status'] == 'timeout' and 'run time limit (3 s)' in hung['error']
    assert 3.0 <= hung['wall_s'] < 10.0
    died = rows['bumps-001-off-s0']
    assert died['status'] == 'failed' and 'worker process died (exit code 9)' in died['error']
    raised = [r for r in rows.values() if r['seed'] == 1 and r['mode'] == 'off']
    assert raised and all(r['status'] == 'failed' and 'ValueError: ' in r['error']
                          and 'a run that raises' in r['error'] for r in raised)
    assert counts == {'ok': 16 - 2 - len(raised), 'failed': 1 + len(raised), 'timeout': 1,
                      'skipped': 0}
    assert all(r['status'] == 'ok' and math.isfinite(r['final_lateral_offset_cm'])
               for r in rows.values() if r['run_id'] not in ('bumps-001-on-s0',
                                                             'bumps-001-off-s0')
               and not (r['seed'] == 1 and r['mode'] == 'off'))
    assert wall < 30.0
    report = (tmp_path / 'report.md').read_text()
    assert '## Failed and timed-out runs' in report and 'bumps-001-on-s0 | timeout' in report


def test_a_folder_of_another_campaign_is_refused_and_the_same_one_resumed(tmp_path):
    spec = parse_spec({**SPEC, 'run_time_limit': 30})
    executor = LocalExecutor(1, function='campaign_fakes:figures')
    run_campaign(spec, tmp_path, executor, show_progress=False, report=False)
    with pytest.raises(StoreError, match='pass --resume'):
        run_campaign(spec, tmp_path, executor, show_progress=False, report=False)
    counts = run_campaign(spec, tmp_path, executor, resume=True, show_progress=False,
                          report=False)
    assert counts == {'ok': 0, 'failed': 0, 'timeout': 0, 'skipped': 16}
    other = parse_spec({**SPEC, 'seed': 6})
    with pytest.raises(StoreError, match='another spec'):
        run_campaign(other, tmp_path, executor, resume=True, show_progress=False)


def test_a_torn_last_journal_line_is_dropped_on_resume(tmp_path):
    spec = parse_spec({**SPEC, 'run_time_limit': 30})
    executor = LocalExecutor(1, function='campaign_fakes:figures')
    run_campaign(spec, tmp_path, executor, show_progress=False, report=False)
    journal = tmp_path / 'journal.jsonl'
    lines = journal.read_text().splitlines()
    # The last row half-written, as a kill -9 mid-write leaves it.
    journal.write_text('\n'.join(lines[:-1]) + '\n' + lines[-1][:25])
    assert len(read_journal(journal)) == 15
    counts = run_campaign(spec, tmp_path, executor, resume=True, show_progress=False,
                          report=False)
    assert counts['ok'] == 1 and counts['skipped'] == 15
    assert len(read_journal(journal)) == 16
    assert all(json.loads(line) for line in journal.read_text().splitlines())


def _worker_processes():
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                command = (entry / 'cmdline').read_bytes().replace(b'\0', b' ')
            except OSError:
                continue
            if b'duaxel_control.campaign.worker' in command and b'campaign_fakes' in command:
                found.append(int(entry.name))
    return found


def test_kill_9_half_way_then_resume_reruns_only_the_runs_in_flight(tmp_path):
    spec = spec_file(tmp_path, run_time_limit=30)
    output = tmp_path / 'out'
    domain_text = ','.join(map(str, domains()))
    command = [sys.executable, '-m', 'duaxel_control.campaign.cli', 'run', str(spec),
               '--output', str(output), '--jobs', '2', '--quiet', '--domains', domain_text,
               '--run-function', 'campaign_fakes:slow_figures']
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join([str(ROOT / 'test'), str(ROOT)]),
           'FAKE_RUN_SECONDS': '0.7'}
    campaign = subprocess.Popen(command, env=env, cwd=tmp_path)
    journal = output / 'journal.jsonl'
    deadline = time.monotonic() + 60
    while len(read_journal(journal)) < 5 and time.monotonic() < deadline:
        time.sleep(0.05)
    campaign.send_signal(signal.SIGKILL)
    campaign.wait(timeout=10)
    before = read_journal(journal)
    assert 5 <= len(before) < 16
    # The killed campaign's workers end themselves (they would hold their ROS domains).
    deadline = time.monotonic() + 10
    while _worker_processes() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _worker_processes()
    resumed = subprocess.run(command + ['--resume'], env=env, cwd=tmp_path, timeout=120,
                             capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    after = read_journal(journal)
    assert sorted(after) == sorted(r.run_id for r in plan_runs(parse_spec(SPEC)))
    # The runs done before the kill were kept as they were; only the others ran again.
    for run_id, row in before.items():
        assert after[run_id] == row
    sessions = [json.loads(line) for line in (output / 'sessions.jsonl').read_text()
                .splitlines()]
    assert len(sessions) == 1            # the killed one never wrote its end
    assert sessions[0]['ok'] == 16 - len(before) and sessions[0]['skipped'] == len(before)
    assert len(journal.read_text().splitlines()) == 16      # no run recorded twice
    assert {r['session'] for r in after.values() if r['run_id'] not in before} == \
        {sessions[0]['session']}
    assert pq.read_table(output / 'runs.parquet').num_rows == 16


def test_domain_leases_are_exclusive_on_the_host(tmp_path):
    ids = [7, 8]
    first, hold = lease_domain(ids, folder=tmp_path)
    second, hold2 = lease_domain(ids, folder=tmp_path)
    assert {first, second} == set(ids)
    with pytest.raises(RuntimeError, match='no free ROS domain'):
        lease_domain(ids, timeout=0.3, folder=tmp_path)
    # Another process cannot take a held id either (flock is per open file, host-wide).
    taken = subprocess.run([sys.executable, '-c', (
        'from duaxel_control.campaign.worker import lease_domain\n'
        f'lease_domain({ids}, timeout=0.3, folder={str(tmp_path)!r})')],
        capture_output=True, text=True, env={**os.environ, 'PYTHONPATH': str(ROOT)})
    assert taken.returncode != 0 and 'no free ROS domain' in taken.stderr
    hold.close()
    again, hold3 = lease_domain(ids, folder=tmp_path)
    assert again == first
    hold2.close()
    hold3.close()


def test_the_report_has_its_sections_and_figures(tmp_path):
    spec = parse_spec({**SPEC, 'run_time_limit': 30,
                       'metrics': ['final_lateral_offset_cm', 'final_heading_error_deg']})
    run_campaign(spec, tmp_path, LocalExecutor(2, function='campaign_fakes:figures'),
                 show_progress=False)
    report = (tmp_path / 'report.md').read_text()
    for heading in ('# Campaign `fake`', '## Distributions per family and mode',
                    '## on vs off, paired (same terrain, same seed)', '## Per case',
                    '## Worst runs', '## Failed and timed-out runs'):
        assert heading in report, heading
    # The fake ON is half of OFF on every pair: it wins all of them.
    assert '| final_lateral_offset_cm | **all** | 8 (4) | 100 % [100, 100] |' in report
    assert f'--scenario {tmp_path}/scenarios/' in report and '--modes off --seed' in report
    figures = sorted(p.name for p in (tmp_path / 'figures').glob('*.png'))
    assert figures == ['distribution_final_heading_error_deg.png',
                       'distribution_final_lateral_offset_cm.png',
                       'paired_on_off_final_heading_error_deg.png',
                       'paired_on_off_final_lateral_offset_cm.png']
    for name in figures:
        assert (tmp_path / 'figures' / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    # campaign report DIR writes the same page again.
    (tmp_path / 'report.md').unlink()
    assert main(['report', str(tmp_path)]) == 0
    assert (tmp_path / 'report.md').read_text() == report


def test_store_rows_keep_plan_order_whatever_order_runs_finish(tmp_path):
    spec = parse_spec(SPEC)
    runs = plan_runs(spec)
    store = ResultStore(tmp_path)
    store.open(spec, [r.run_id for r in runs])
    for run in reversed(runs):
        store.append({'run_id': run.run_id, 'status': 'ok', 'x': 1.0})
    store.close()
    table = pq.read_table(tmp_path / 'runs.parquet')
    assert table.column('run_id').to_pylist() == [r.run_id for r in runs]
