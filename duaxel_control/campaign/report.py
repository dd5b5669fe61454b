"""``campaign report DIR``: ``DIR/report.md`` with PNG figures under ``DIR/figures/``.

Sections: the campaign (runs by status, wall time, runs per hour); per family and mode, the
distribution of each metric (box plots, ``distribution_<metric>.png``); the paired comparisons
(ON vs OFF, and any other pair of modes the campaign ran: same terrain, same seed; win rate and
median gain with bootstrap intervals over terrains, :mod:`.stats`; ``paired_<metric>.png``);
per case, the median and 95th percentile of each metric; the worst runs, each with the command
that re-runs it; the failed and timed-out runs with their errors. The metrics are those the
spec names (``metrics:``), from the rows of ``runs.parquet`` (or the journal of a campaign in
progress).
"""

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (after the backend)
import numpy as np  # noqa: E402

from duaxel_control.campaign.spec import DEFAULT_METRICS  # noqa: E402
from duaxel_control.campaign.stats import paired, percentile  # noqa: E402
from duaxel_control.campaign.store import read_rows, read_sessions  # noqa: E402

#: Mode pairs compared when both were run: (mode judged, its baseline).
PAIRS = (('on', 'off'), ('follow-on', 'follow-off'), ('steer-only', 'off'),
         ('scaling-only', 'off'))
#: Worst runs listed per metric.
WORST = 10


def _metrics(directory, rows):
    """The spec's metrics (``campaign.json``), else the defaults; those the rows have."""
    try:
        manifest = json.loads((Path(directory) / 'campaign.json').read_text(encoding='utf-8'))
        metrics = manifest.get('metrics') or DEFAULT_METRICS
    except OSError:
        metrics = DEFAULT_METRICS
    return [m for m in metrics if any(isinstance(r.get(m), float) for r in rows)]


def _fmt(value, digits=3):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return 'n/a'
    return f'{value:.{digits}g}'


def _ok_values(rows, metric):
    return [float(r[metric]) for r in rows if r.get('status') == 'ok'
            and isinstance(r.get(metric), float) and math.isfinite(r[metric])]


def rerun_command(directory, row):
    """The command that re-runs one row's run with the experiment CLI."""
    return (f'scripts/run.sh experiment --scenario {directory}/{row["scenario"]} '
            f'--modes {row["mode"]} --seed {row["seed"]} --no-bags '
            f'--output results/{row["run_id"]}')


def _distribution_figure(rows, metric, path):
    groups = {}
    for row in rows:
        if row.get('status') == 'ok' and isinstance(row.get(metric), float) \
                and math.isfinite(row[metric]):
            groups.setdefault((row['family'], row['mode']), []).append(row[metric])
    if not groups:
        return False
    keys = sorted(groups)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(keys) + 2), 4.2))
    ax.boxplot([groups[k] for k in keys], showfliers=True, whis=(5, 95))
    ax.set_xticks(range(1, len(keys) + 1), [f'{f}\n{m}' for f, m in keys], fontsize=8)
    values = np.concatenate([groups[k] for k in keys])
    if values.min() > 0 and values.max() / values.min() > 50:
        ax.set_yscale('log')
    ax.set_ylabel(metric)
    ax.set_title(f'{metric}: per family and mode (box 25-75 %, whiskers 5-95 %)', fontsize=10)
    ax.grid(True, axis='y', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _paired_figure(rows, metric, a, b, path):
    points = {}
    for row in rows:
        if row.get('status') == 'ok' and row['mode'] in (a, b) \
                and isinstance(row.get(metric), float) and math.isfinite(row[metric]):
            points.setdefault((row['case'], row.get('split'), row['terrain'], row['seed']),
                              {})[row['mode']] = row[metric]
    pairs = [(k[0], v[b], v[a]) for k, v in points.items() if a in v and b in v]
    if not pairs:
        return False
    fig, ax = plt.subplots(figsize=(5.2, 5.0))
    for case in dict.fromkeys(p[0] for p in pairs):
        xs = [p[1] for p in pairs if p[0] == case]
        ys = [p[2] for p in pairs if p[0] == case]
        ax.scatter(xs, ys, s=12, alpha=0.7, label=case)
    values = np.array([v for p in pairs for v in p[1:]])
    positive = values[values > 0]
    if positive.size == values.size and positive.size and positive.max() / positive.min() > 50:
        ax.set_xscale('log')
        ax.set_yscale('log')
    low, high = values.min(), values.max()
    ax.plot([low, high], [low, high], 'k--', lw=0.8, label=f'{a} = {b}')
    ax.set_xlabel(f'{metric}, {b}')
    ax.set_ylabel(f'{metric}, {a}')
    ax.set_title(f'{a} vs {b}, paired (below the line: {a} better)', fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _summary(directory, rows, sessions):
    statuses = {s: sum(r['status'] == s for r in rows) for s in ('ok', 'failed', 'timeout')}
    planned = []
    try:
        manifest = json.loads((Path(directory) / 'campaign.json').read_text(encoding='utf-8'))
        planned = manifest.get('runs', [])
    except OSError:
        manifest = {}
    first = rows[0] if rows else {}
    lines = [f'# Campaign `{first.get("campaign", manifest.get("name", "?"))}`', '',
             f'Spec hash `{first.get("spec_hash", manifest.get("spec_hash", "?"))}`; '
             f'{len(rows)} of {len(planned) or len(rows)} planned runs recorded: '
             f'{statuses["ok"]} ok, {statuses["failed"]} failed, {statuses["timeout"]} timed out.']
    wall = sum(s['ended'] - s['started'] for s in sessions)
    ran = sum(s.get('ok', 0) + s.get('failed', 0) + s.get('timeout', 0) for s in sessions)
    if wall > 0 and ran:
        executors = ', '.join(sorted({s['executor'] for s in sessions}))
        lines.append(f'Wall time {wall / 60:.1f} min over {len(sessions)} session(s) '
                     f'({executors}): {ran} runs, {3600 * ran / wall:.0f} runs/hour; '
                     f'mean run {np.mean([r["wall_s"] for r in rows]):.1f} s of wall time.')
    cpu = [r['cpu_s'] for r in rows if isinstance(r.get('cpu_s'), float)
           and math.isfinite(r['cpu_s'])]
    if cpu:
        lines.append(f"CPU time of the runs' worker processes: mean {np.mean(cpu):.1f} s a run "
                     f'({len(cpu)} runs measured), {len(rows) * np.mean(cpu) / 60:.1f} min for '
                     'all of them.')
    families = sorted({(r['family'], r['case']) for r in rows})
    lines += ['', 'Cases: ' + ', '.join(f'`{c}` ({f})' for f, c in families) + '.']
    return lines


def _paired_section(rows, metrics, figures, directory):
    modes = {r['mode'] for r in rows}
    lines = []
    for a, b in PAIRS:
        if a not in modes or b not in modes:
            continue
        lines += ['', f'## {a} vs {b}, paired (same terrain, same seed)', '',
                  f'A pair is a win for `{a}` when its error is smaller (ties count half). '
                  '95 % intervals: bootstrap over terrains (the seeds of a terrain resampled '
                  'together), 2000 resamples, seeded.', '',
                  f'| metric | runs | pairs (terrains) | {a} win rate [95 % CI] | median {a} '
                  f'| median {b} | p95 {a} | p95 {b} | median gain {b} - {a} [95 % CI] |',
                  '|---|---|---|---|---|---|---|---|---|']
        families = sorted({r['family'] for r in rows})
        cases = list(dict.fromkeys(r['case'] for r in rows))
        groups = [('**all**', rows)]
        if len(families) > 1:
            groups += [(f, [r for r in rows if r['family'] == f]) for f in families]
        if len(cases) > 1:
            groups += [(f'case `{c}`', [r for r in rows if r['case'] == c]) for c in cases]
        for metric in metrics:
            for label, mine in groups:
                result = paired(mine, metric, a, b)
                if result is None:
                    continue
                lines.append(
                    f'| {metric} | {label} | {result.pairs} ({result.terrains}) '
                    f'| {100 * result.win_rate:.0f} % [{100 * result.win_ci[0]:.0f}, '
                    f'{100 * result.win_ci[1]:.0f}] | {_fmt(result.median_a)} | '
                    f'{_fmt(result.median_b)} | {_fmt(result.p95_a)} | {_fmt(result.p95_b)} | '
                    f'{_fmt(result.median_gain)} [{_fmt(result.gain_ci[0])}, '
                    f'{_fmt(result.gain_ci[1])}] |')
        for metric in metrics:
            name = f'paired_{a}_{b}_{metric}.png'
            if _paired_figure(rows, metric, a, b, figures / name):
                lines += ['', f'![{a} vs {b}: {metric}](figures/{name})']
    return lines


def _cases_section(rows, metrics):
    lines = ['', '## Per case', '', '| case | family | mode | runs ok | ' + ' | '.join(
        f'{m} median / p95' for m in metrics) + ' |', '|---|---|---|---|' + '---|' * len(metrics)]
    for case in dict.fromkeys(r['case'] for r in rows):
        for mode in dict.fromkeys(r['mode'] for r in rows):
            mine = [r for r in rows if r['case'] == case and r['mode'] == mode]
            if not mine:
                continue
            cells = []
            for metric in metrics:
                values = _ok_values(mine, metric)
                cells.append(f'{_fmt(percentile(values, 50))} / {_fmt(percentile(values, 95))}')
            ok = sum(r['status'] == 'ok' for r in mine)
            lines.append(f'| {case} | {mine[0]["family"]} | {mode} | {ok} | '
                         + ' | '.join(cells) + ' |')
    return lines


def _worst_section(rows, metrics, directory):
    lines = ['', '## Worst runs', '']
    for metric in metrics[:2]:
        ranked = sorted((r for r in rows if r.get('status') == 'ok'
                         and isinstance(r.get(metric), float) and math.isfinite(r[metric])),
                        key=lambda r: -r[metric])[:WORST]
        if not ranked:
            continue
        lines += [f'By `{metric}`:', '', '| run | case | mode | seed | value | re-run |',
                  '|---|---|---|---|---|---|']
        for row in ranked:
            lines.append(f'| {row["run_id"]} | {row["case"]} | {row["mode"]} | {row["seed"]} | '
                         f'{_fmt(row[metric], 4)} | `{rerun_command(directory, row)}` |')
        lines.append('')
    unsettled = [r for r in rows if r.get('status') == 'ok'
                 and r.get('settled_on_flat_ground') is False]
    if unsettled:
        lines += [f'{len(unsettled)} ok run(s) ended with a wheel still on an obstacle (final '
                  'figures NaN): ' + ', '.join(r['run_id'] for r in unsettled[:20]), '']
    return lines


def _failed_section(rows, directory):
    failed = [r for r in rows if r.get('status') != 'ok']
    lines = ['', '## Failed and timed-out runs', '']
    if not failed:
        return lines + ['None.']
    lines += ['| run | status | error (last line) | re-run |', '|---|---|---|---|']
    for row in failed:
        last = (row.get('error') or '').strip().splitlines()[-1:] or ['']
        text = last[0].replace('|', '\\|')[:200]
        lines.append(f'| {row["run_id"]} | {row["status"]} | {text} | '
                     f'`{rerun_command(directory, row)}` |')
    return lines


def write_report(directory):
    """Write ``report.md`` and its figures into the campaign folder; returns its path."""
    directory = Path(directory)
    rows = read_rows(directory)
    sessions = read_sessions(directory)
    figures = directory / 'figures'
    figures.mkdir(exist_ok=True)
    metrics = _metrics(directory, rows)
    lines = _summary(directory, rows, sessions)
    lines += ['', '## Distributions per family and mode', '']
    for metric in metrics:
        name = f'distribution_{metric}.png'
        if _distribution_figure(rows, metric, figures / name):
            lines += [f'![{metric} per family and mode](figures/{name})', '']
    lines += _paired_section(rows, metrics, figures, directory)
    lines += _cases_section(rows, metrics)
    lines += _worst_section(rows, metrics, directory)
    lines += _failed_section(rows, directory)
    path = directory / 'report.md'
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return path
