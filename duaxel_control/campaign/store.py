"""A campaign's results: an append-only journal, ``runs.parquet`` rewritten from it, resumable.

Layout of a campaign's output folder ``DIR``::

    campaign.json       name, spec hash, metrics, the planned run ids in order (written first)
    journal.jsonl       one JSON row per finished run, appended and fsync'ed as it finishes
    sessions.jsonl      one line per invocation: executor, start and end, runs done
    runs.parquet        every row of the journal, in plan order (rewritten atomically)
    scenarios/<run_id>.yaml

Crash safety: a row is in the journal before the run counts as done, and ``runs.parquet`` is
written to a temporary file and renamed over the old one, so a ``kill -9`` at any moment leaves
at worst a torn last journal line (ignored on reading) and the previous Parquet file. Resuming
(:meth:`ResultStore.open` with ``resume=True``) reads the journal: every run with a row is done
(``ok``, ``failed`` or ``timeout``), every other run is run again, in whatever state it was
interrupted. A folder holding another campaign (another spec hash) is refused.

A row (:func:`result_row`): ``campaign``, ``spec_hash``, ``run_id``, ``split``, ``case`` (its
name), ``case_index``, ``family``, ``member``, ``terrain``, ``combo``, ``mode``, ``seed``,
``status``, ``error``, ``wall_s``, ``cpu_s``, ``node``, ``domain``, ``session`` (which
invocation ran it), ``finished``, ``scenario`` (the file, relative to ``DIR``), every sampled
parameter under its own name and every scalar metric under its own name.
"""

import json
import math
import os
from pathlib import Path
import time

import pyarrow as pa
import pyarrow.parquet as pq

#: Seconds between two rewrites of ``runs.parquet`` while a campaign runs.
PARQUET_INTERVAL = 5.0
#: The columns every row starts with, in this order.
KEY_COLUMNS = ('campaign', 'spec_hash', 'run_id', 'split', 'case', 'case_index', 'family',
               'member', 'terrain', 'combo', 'mode', 'seed', 'status', 'error', 'wall_s', 'cpu_s',
               'node', 'domain', 'session', 'finished', 'scenario')


class StoreError(RuntimeError):
    """The output folder cannot take this campaign (another campaign's, or unreadable)."""


def result_row(spec, run, result, session):
    """The row of one finished run (see the module docstring)."""
    row = {
        'campaign': spec.name, 'spec_hash': spec.spec_hash, 'run_id': run.run_id,
        'split': run.split, 'case': run.label, 'case_index': run.case, 'family': run.family,
        'member': run.member, 'terrain': run.terrain, 'combo': run.combo, 'mode': run.mode,
        'seed': run.seed, 'status': result.status, 'error': result.error,
        'wall_s': float(result.wall_s), 'cpu_s': float(result.cpu_s), 'node': result.node,
        'domain': int(result.domain),
        'session': session, 'finished': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
        'scenario': f'scenarios/{run.run_id}.yaml',
    }
    for name, value in run.params.items():
        row.setdefault(name, value)
    for name, value in result.metrics.items():
        row.setdefault(name, value)
    return row


def _json_safe(row):
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}


def _restore(row):
    return {k: (math.nan if v is None and k not in KEY_COLUMNS else v) for k, v in row.items()}


def read_journal(path):
    """The rows of a journal, the last row of each run id winning; a torn last line skipped."""
    rows = {}
    try:
        lines = Path(path).read_text(encoding='utf-8').splitlines()
    except FileNotFoundError:
        return rows
    for number, line in enumerate(lines):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if number == len(lines) - 1:
                break       # the line being written when the campaign was killed
            raise StoreError(f'{path}:{number + 1}: not a JSON row') from None
        rows[row['run_id']] = _restore(row)
    return rows


def _column(values):
    try:
        return pa.array(values, from_pandas=True)
    except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError):
        return pa.array([None if v is None else json.dumps(v) for v in values])


def table(rows):
    """A ``pyarrow.Table`` of rows (dicts).

    The key columns first, then every other in order of first appearance; a missing value is
    null.
    """
    names = list(KEY_COLUMNS)
    for row in rows:
        names += [name for name in row if name not in names]
    return pa.table({name: _column([row.get(name) for row in rows]) for name in names})


def write_parquet(rows, path):
    """Write ``rows`` to ``path`` atomically (a temporary file renamed over it)."""
    path = Path(path)
    temporary = path.with_name(path.name + '.tmp')
    pq.write_table(table(rows), temporary)
    os.replace(temporary, path)


def read_sessions(directory):
    """The invocations of a campaign folder (``sessions.jsonl``), oldest first."""
    path = Path(directory) / 'sessions.jsonl'
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text(encoding='utf-8').splitlines()
            if line.strip()]


def read_rows(directory):
    """Every row of a campaign folder: from the journal if there is one, else the Parquet."""
    directory = Path(directory)
    rows = read_journal(directory / 'journal.jsonl')
    if rows:
        order = ResultStore(directory).planned()
        rank = {run_id: i for i, run_id in enumerate(order)}
        return sorted(rows.values(), key=lambda r: rank.get(r['run_id'], len(rank)))
    parquet = directory / 'runs.parquet'
    if parquet.exists():
        return pq.read_table(parquet).to_pylist()
    raise StoreError(f'{directory}: no campaign results here (no journal.jsonl or '
                     'runs.parquet)')


class ResultStore:
    """The results of one campaign in ``directory`` (see the module docstring)."""

    def __init__(self, directory):
        self.directory = Path(directory)
        self.journal = self.directory / 'journal.jsonl'
        self.parquet = self.directory / 'runs.parquet'
        self.manifest = self.directory / 'campaign.json'
        self.rows = {}
        self._order = []
        self._written = 0.0
        self._stream = None

    def planned(self):
        """The planned run ids in order (from ``campaign.json``; empty if none)."""
        try:
            return json.loads(self.manifest.read_text(encoding='utf-8'))['runs']
        except FileNotFoundError:
            return []

    def open(self, spec, run_ids, *, resume=False, kind='run'):
        """Take the folder for this campaign; returns the ids of the runs already done.

        Without ``resume`` the folder must hold no campaign yet; with it, the same one
        (same spec hash and ``kind``), or none.
        """
        self.directory.mkdir(parents=True, exist_ok=True)
        if self.manifest.exists():
            manifest = json.loads(self.manifest.read_text(encoding='utf-8'))
            if not resume:
                raise StoreError(f'{self.directory}: holds campaign {manifest["name"]!r} '
                                 'already: pass --resume to continue it, or choose another '
                                 '--output')
            if manifest['spec_hash'] != spec.spec_hash or manifest.get('kind') != kind:
                raise StoreError(f'{self.directory}: holds campaign {manifest["name"]!r} of '
                                 f'another spec (hash {manifest["spec_hash"]}, this spec '
                                 f'{spec.spec_hash}): not resuming it with this one')
        manifest = {'name': spec.name, 'spec_hash': spec.spec_hash, 'kind': kind,
                    'source': spec.source, 'metrics': list(spec.metrics),
                    'runs': list(run_ids)}
        temporary = self.manifest.with_name('campaign.json.tmp')
        temporary.write_text(json.dumps(manifest, indent=1) + '\n', encoding='utf-8')
        os.replace(temporary, self.manifest)
        self._order = list(run_ids)
        self.rows = read_journal(self.journal)
        self._repair_journal()
        self._stream = open(self.journal, 'a', encoding='utf-8')
        return set(self.rows)

    def _repair_journal(self):
        """Drop a torn last line, so the next row starts on a line of its own."""
        if not self.journal.exists():
            return
        data = self.journal.read_bytes()
        if data and not data.endswith(b'\n'):
            cut = data.rfind(b'\n') + 1
            with open(self.journal, 'r+b') as stream:
                stream.truncate(cut)

    def append(self, row):
        """Record one finished run (journal first, fsync'ed), and now and then the Parquet."""
        self._stream.write(json.dumps(_json_safe(row)) + '\n')
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self.rows[row['run_id']] = row
        if time.monotonic() - self._written > PARQUET_INTERVAL:
            self.flush()

    def ordered_rows(self):
        """The rows in plan order (runs not planned this time last)."""
        rank = {run_id: i for i, run_id in enumerate(self._order)}
        return sorted(self.rows.values(), key=lambda r: rank.get(r['run_id'], len(rank)))

    def flush(self):
        """Rewrite ``runs.parquet`` from every row."""
        if self.rows:
            write_parquet(self.ordered_rows(), self.parquet)
        self._written = time.monotonic()

    def record_session(self, entry):
        """Append one invocation's summary (``sessions.jsonl``: executor, start, end, counts)."""
        with open(self.directory / 'sessions.jsonl', 'a', encoding='utf-8') as stream:
            stream.write(json.dumps(entry) + '\n')

    def close(self):
        """Write the Parquet file and close the journal."""
        self.flush()
        if self._stream is not None:
            self._stream.close()
            self._stream = None
