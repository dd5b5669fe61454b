"""Running a campaign: plan, write the scenario files, execute what is not done, record, report.

:func:`run_campaign` is ``campaign run``: the spec is validated and every run planned
(:mod:`.plan`) before anything runs; each run's scenario is written under ``DIR/scenarios``;
the runs not yet in the folder's journal go to the executor, terrain by terrain across the
cases, and each result is recorded as it arrives (:mod:`.store`) under a progress bar with an
ETA. A run that fails or times out is recorded so and the campaign goes on. At the end,
``runs.parquet`` and ``report.md`` (:mod:`.report`) are written. :func:`execute` is the shared
middle part, which tuning (:mod:`.tune`) uses for its trials too.
"""

import os
from pathlib import Path
import sys
import time
import uuid

from tqdm import tqdm

from duaxel_control.campaign.plan import plan_runs, scenario_text, write_scenarios
from duaxel_control.campaign.worker import RunRequest
from duaxel_control.campaign.store import result_row, ResultStore

def session_id():
    """A short id of this invocation (which session ran a row)."""
    return f'{time.strftime("%Y%m%dT%H%M%S")}-{os.getpid()}-{uuid.uuid4().hex[:6]}'


def execute(spec, runs, executor, store, *, limit, show_progress=True, desc=None,
            session=None):
    """Run ``runs`` not yet in ``store`` on ``executor``; record each; returns the counts.

    ``store`` is an opened :class:`~.store.ResultStore`; rows of runs it holds are kept, the
    others are run terrain by terrain across the cases (the first terrain of every case, then
    the second, ...), so the runs done by any moment, an interrupted campaign's too, sample
    every family alike. Returns ``{'ok': n, 'failed': n, 'timeout': n, 'skipped': n}``
    (skipped = already done).
    """
    session = session or session_id()
    by_id = {run.run_id: run for run in runs}
    pending = sorted((run for run in runs if run.run_id not in store.rows),
                     key=lambda run: (run.member, run.split, run.case))
    counts = {'ok': 0, 'failed': 0, 'timeout': 0, 'skipped': len(runs) - len(pending)}
    requests = [RunRequest(run.run_id, scenario_text(run), run.mode, run.seed)
                for run in pending]
    started = time.time()
    try:
        with tqdm(total=len(runs), initial=counts['skipped'], unit='run',
                  desc=desc or spec.name, file=sys.stderr, disable=not show_progress,
                  smoothing=0.1, dynamic_ncols=True, mininterval=1.0) as bar:
            for result in executor.run(requests, limit):
                store.append(result_row(spec, by_id[result.run_id], result, session))
                counts[result.status] += 1
                bar.update(1)
                if counts['failed'] or counts['timeout']:
                    bar.set_postfix(failed=counts['failed'], timeout=counts['timeout'])
    finally:
        store.record_session({'session': session, 'executor': executor.describe(),
                              'started': started, 'ended': time.time(), **counts})
    store.flush()
    return counts


def run_campaign(spec, output, executor, *, resume=False, show_progress=True, report=True):
    """``campaign run``: every run of ``spec`` into the folder ``output``; returns the counts.

    Raises :class:`~.values.SpecError` (a bad spec or terrain, before any run) or
    :class:`~.store.StoreError` (the folder holds another campaign).
    """
    output = Path(output)
    runs = plan_runs(spec)
    store = ResultStore(output)
    store.open(spec, [run.run_id for run in runs], resume=resume)
    try:
        write_scenarios(runs, output / 'scenarios')
        counts = execute(spec, runs, executor, store, limit=spec.run_time_limit,
                         show_progress=show_progress, desc=f'{spec.name} ({executor.describe()})')
    finally:
        store.close()
    if report:
        from duaxel_control.campaign.report import write_report  # matplotlib only here

        write_report(output)
    return counts
