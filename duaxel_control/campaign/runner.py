"""One campaign run: ``run_one(request) -> {metric: value}``.

The one module of the campaign package that knows how a scenario is driven: it writes the run's
scenario text to a file of its own, drives it with :func:`duaxel_control.sim.run.run_scenario`
in the run's mode and plant seed on the ROS-free
:class:`~duaxel_control.sim.library_loop.LibraryLoop` (no bag, no plots, no CSV) and returns the
scalar figures of that run's ``summary.json`` (:func:`duaxel_control.sim.metrics.summarise`).
The library loop gives the ROS loop's figures to the bit (``test/test_library_loop.py``), so a
run's figures are exactly those of ``scripts/run.sh experiment --scenario <its file> --modes
<mode> --seed <seed>``, which drives the nodes over ROS. Executors never call this directly: a
worker process does (:mod:`.worker`), in a ROS domain of its own, and measures the run's wall
time and outcome around it.
"""

from pathlib import Path
import sys
import tempfile

from duaxel_control.sim.closed_loop import LoopStalled
from duaxel_control.sim.jobs import RUN_ATTEMPTS
from duaxel_control.sim.library_loop import LibraryLoop
from duaxel_control.sim.modes import FOLLOW_MODES
from duaxel_control.sim.run import run_scenario, waypoints_of
from duaxel_control.sim.metrics import summarise
from duaxel_control.sim.scenario import load_scenario

def run_one(request):
    """Drive one run (a :class:`~.worker.RunRequest`); its figures ``{metric: float or bool}``.

    A lockstep run is deterministic, so a run that stalled (a starved middleware, not a
    result) is driven again, as the experiment does, up to ``RUN_ATTEMPTS`` times.
    """
    with tempfile.TemporaryDirectory(prefix='duaxel_campaign_run_') as folder:
        path = Path(folder) / f'{request.run_id}.yaml'
        path.write_text(request.scenario_text, encoding='utf-8')
        scenario = load_scenario(path)
        for attempt in range(1, RUN_ATTEMPTS + 1):
            try:
                record = run_scenario(path, request.mode, seed=request.seed, loop=LibraryLoop)
                break
            except LoopStalled as error:
                if attempt == RUN_ATTEMPTS:
                    raise LoopStalled(f'{error} ({attempt} attempts)') from error
                print(f'campaign: {request.run_id}: {error}; running it again', file=sys.stderr)
    waypoints = waypoints_of(scenario) if request.mode in FOLLOW_MODES else None
    summary = summarise(record, waypoints)
    if 'goal_reached' in record:
        summary['goal_reached'] = bool(record['goal_reached'])
    return {key: (value if isinstance(value, bool) else float(value))
            for key, value in summary.items() if isinstance(value, (bool, int, float))}
