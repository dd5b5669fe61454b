"""Campaigns on the closed loop: re-runnable scenario files, and Ray against the local pool.

Every campaign run here drives the plant and the controller on the ROS-free library loop, in worker
processes of their own ROS domains (``sim``); re-running a run's scenario file with the experiment
drives the nodes over ROS topics, and must give the same figures. The campaign is tiny: the flat
scenario for 3 s and one bump under a wheel track on a 10 s drive, ON and OFF, one seed.
"""

import json
import math

import pyarrow.parquet as pq
import pytest

from duaxel_control.campaign.campaign import run_campaign
from duaxel_control.campaign.executors import LocalExecutor
from duaxel_control.campaign.spec import parse_spec
from duaxel_control.sim.experiment import main as experiment

pytestmark = pytest.mark.sim

SPEC = {
    'name': 'tiny', 'seed': 11, 'seeds': 1, 'modes': ['on', 'off'], 'run_time_limit': 120,
    'cases': [
        {'scenario': 'flat', 'duration': 3},
        {'family': 'obstacles', 'name': 'bump', 'count': 1, 'base': 'flat', 'speed': 0.4,
         'duration': 10, 'controller': {'kp': 1.0},
         'obstacles': [{'type': 'bump', 'height': [0.05, 0.08], 'length': 0.5, 'x': [1.5, 2.0],
                        'side': {'choice': ['right', 'left']}}]},
    ],
}
#: Columns that say where and when a run ran, not what it gave.
CIRCUMSTANCES = ('wall_s', 'cpu_s', 'node', 'domain', 'session', 'finished')


def same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a)
                      and math.isnan(b))


@pytest.fixture(scope='module')
def local_campaign(tmp_path_factory):
    output = tmp_path_factory.mktemp('local_campaign')
    counts = run_campaign(parse_spec(SPEC), output, LocalExecutor(2),
                          show_progress=False, report=False)
    assert counts['ok'] == 4, counts
    return output, pq.read_table(output / 'runs.parquet').to_pylist()


def test_runs_give_the_figures_of_the_experiment_and_compensation_helps_on_the_bump(
        local_campaign):
    _, rows = local_campaign
    by_id = {r['run_id']: r for r in rows}
    assert set(by_id) == {'flat-000-on-s0', 'flat-000-off-s0', 'bump-000-on-s0',
                          'bump-000-off-s0'}
    for row in rows:
        assert row['status'] == 'ok' and row['settled_on_flat_ground'] is True
    # One-sided bump at kp 1.0: measured 0.05 / 0.26 deg (ON / OFF) with these samples.
    assert by_id['bump-000-on-s0']['final_heading_error_deg'] < \
        by_id['bump-000-off-s0']['final_heading_error_deg']
    assert by_id['flat-000-on-s0']['final_heading_error_deg'] < 0.01


@pytest.mark.usefixtures('closed_loop_on_shared_context')
def test_a_materialised_scenario_file_reruns_the_run_exactly(local_campaign, tmp_path):
    output, rows = local_campaign
    row = next(r for r in rows if r['run_id'] == 'bump-000-on-s0')
    assert experiment(['--scenario', str(output / row['scenario']), '--modes', row['mode'],
                       '--seed', str(row['seed']), '--no-bags', '--no-plots', '--quiet',
                       '--output', str(tmp_path)]) == 0
    summary = json.loads((tmp_path / 'summary.json').read_text())[row['mode']]
    for metric, value in summary.items():
        assert same(row[metric], value), metric       # to the bit


def test_a_two_node_ray_cluster_runs_on_both_nodes_and_gives_the_same_results(
        local_campaign, tmp_path, monkeypatch):
    # Every Ray socket on loopback: read when Ray is imported (docs/campaigns.md).
    monkeypatch.setenv('RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER', '0')
    ray = pytest.importorskip('ray')
    from ray.cluster_utils import Cluster

    from duaxel_control.campaign.ray_executor import RayExecutor

    _, local_rows = local_campaign
    cluster = Cluster(initialize_head=True,
                      head_node_args={'num_cpus': 1, 'node_ip_address': '127.0.0.1',
                                      'include_dashboard': False})
    try:
        cluster.add_node(num_cpus=1, node_ip_address='127.0.0.1')
        cluster.wait_for_nodes()
        with RayExecutor(cluster.address) as executor:
            counts = run_campaign(parse_spec(SPEC), tmp_path, executor, show_progress=False,
                                  report=False)
            nodes = {node['NodeID'] for node in ray.nodes() if node['Alive']}
    finally:
        ray.shutdown()
        cluster.shutdown()
    assert counts['ok'] == 4
    rows = pq.read_table(tmp_path / 'runs.parquet').to_pylist()
    assert len(nodes) == 2 and {r['node'] for r in rows} == nodes   # tasks ran on both nodes
    assert [r['run_id'] for r in rows] == [r['run_id'] for r in local_rows]
    for ray_row, local_row in zip(rows, local_rows):
        for column in set(ray_row) | set(local_row):
            if column not in CIRCUMSTANCES:
                assert same(ray_row.get(column), local_row.get(column)), column
