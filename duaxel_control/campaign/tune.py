"""``campaign tune``: gains searched with Optuna on training terrain, judged on held-out terrain.

The spec's ``tune:`` section names the parameters and their ranges (within what the nodes'
schemas accept: the ranges' ends are checked, and every trial's values again), the objective
(a statistic, e.g. ``p95``, of one metric over the training runs in one mode) and the sampler's
seed. The training set is the spec's ``cases``; the held-out set its ``held_out`` cases,
sampled from a stream of their own: nothing is tuned on the terrain it is judged on.

Search: Optuna's TPE sampler (seeded), ask-and-tell in this process; each trial is every
training run with the trial's values, dispatched through the campaign's executor (local pool or
Ray tasks) like any campaign's runs. The run, not the trial, is the unit of work: a trial is a
statistic over tens of runs, so dispatching runs keeps every worker busy within a trial on one
machine or a cluster alike, with the same time limits, failure handling and results store, and
Ray stays in one module (Ray Tune would schedule whole trials and need ``ray[tune]``). Trials
run one after the other (TPE's next guess uses every result before it), so a tuning run is
deterministic whatever executor runs it. A trial with a failed or timed-out run, or a NaN
figure, counts as failed (TPE avoids its region).

Resume: every trial's runs are in the folder's journal (``trial<k>-<run id>``); on ``--resume``
the study is replayed from them (same seed, same values, so the same trials) and goes on.

Output: ``tune.md`` and ``tune.json`` (the best values; the objective on the training set; on
the held-out set the shipped defaults against the tuned values, with the paired win rate over
held-out terrains and its bootstrap interval), ``runs.parquet`` (every run).
"""

import copy
from dataclasses import replace
import json
import math
from pathlib import Path

import optuna

from duaxel_control.campaign.campaign import execute, session_id
from duaxel_control.campaign.plan import plan_runs, write_scenarios
from duaxel_control.campaign.schema import (parameter_problems, run_controller_values,
                                            run_follower_values)
from duaxel_control.campaign.stats import paired, statistic
from duaxel_control.campaign.store import ResultStore
from duaxel_control.campaign.values import Choice, IntRange, LogUniform


def _suggest(trial, spec):
    values = {}
    for (section, name), sampler in spec.tune.parameters.items():
        key = f'{section}.{name}'
        if isinstance(sampler, Choice):
            values[key] = trial.suggest_categorical(key, list(sampler.options))
        elif isinstance(sampler, IntRange):
            values[key] = trial.suggest_int(key, sampler.low, sampler.high)
        else:
            values[key] = trial.suggest_float(key, sampler.low, sampler.high,
                                              log=isinstance(sampler, LogUniform))
    return values


def with_values(runs, values, prefix):
    """Copies of ``runs`` with ``values`` (``{'controller.kp': v, ...}``) in their scenarios.

    Each copy's id is ``<prefix>-<run id>`` and its terrain ``<prefix>-<terrain>``. Raises
    ``ValueError`` with the schema's reasons when the values are refused on a run's scenario.
    """
    result = []
    for run in runs:
        scenario = copy.deepcopy(run.scenario)
        params = dict(run.params)
        for key, value in values.items():
            section, _, name = key.partition('.')
            scenario[section] = {**(scenario.get(section) or {}), name: value}
            params[key] = value
        problems = parameter_problems({}, scenario.get('controller') or {},
                                      scenario.get('follower') or {},
                                      cruise_speed=(scenario.get('drive') or {}).get('linear'))
        if problems:
            raise ValueError('; '.join(problems))
        result.append(replace(run, run_id=f'{prefix}-{run.run_id}',
                              terrain=f'{prefix}-{run.terrain}', scenario=scenario,
                              params=params))
    return result


def objective(spec, rows):
    """The tuning objective over a trial's rows, or None if the trial failed (see above)."""
    if any(row['status'] != 'ok' for row in rows):
        return None
    values = [row.get(spec.tune.metric) for row in rows]
    if any(not isinstance(v, float) or not math.isfinite(v) for v in values):
        return None
    return statistic(values, spec.tune.statistic)


def _run(spec, runs, executor, store, output, show_progress, session, desc):
    write_scenarios(runs, Path(output) / 'scenarios')
    execute(spec, runs, executor, store, limit=spec.run_time_limit, show_progress=show_progress,
            desc=desc, session=session)
    return [store.rows[run.run_id] for run in runs if run.run_id in store.rows]


def tune(spec, output, executor, *, trials, resume=False, show_progress=True):
    """Search ``trials`` trials, judge the best on the held-out set; returns ``tune.md``'s path."""
    output = Path(output)
    mode = spec.tune.mode
    train = plan_runs(spec, 'cases', modes=[mode])
    held = plan_runs(spec, 'held_out', modes=[mode])
    store = ResultStore(output)
    store.open(spec, [], resume=resume, kind='tune')
    session = session_id()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction='minimize', sampler=optuna.samplers.TPESampler(
        seed=spec.tune.seed, n_startup_trials=min(5, max(1, trials // 3))))
    history = []
    try:
        for number in range(trials):
            trial = study.ask()
            values = _suggest(trial, spec)
            try:
                runs = with_values(train, values, f'trial{number:03d}')
            except ValueError as refused:
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
                history.append({'trial': number, **values, 'objective': None,
                                'refused': str(refused)})
                continue
            rows = _run(spec, runs, executor, store, output, show_progress, session,
                        f'{spec.name} trial {number + 1}/{trials}')
            value = objective(spec, rows)
            if value is None:
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
            else:
                study.tell(trial, value)
            history.append({'trial': number, **values, 'objective': value})
        best = study.best_trial
        best_values = dict(best.params)
        default_rows = _run(spec, with_values(held, {}, 'heldout-default'), executor, store,
                            output, show_progress, session, f'{spec.name} held out, defaults')
        tuned_rows = _run(spec, with_values(held, best_values, 'heldout-tuned'), executor,
                          store, output, show_progress, session, f'{spec.name} held out, tuned')
        train_default = _run(spec, with_values(train, {}, 'train-default'), executor, store,
                             output, show_progress, session, f'{spec.name} training, defaults')
    finally:
        store.close()
    summary = _summary(spec, history, best, best_values, train, default_rows, tuned_rows,
                       train_default)
    (output / 'tune.json').write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
    path = output / 'tune.md'
    path.write_text(_markdown(spec, summary) + '\n', encoding='utf-8')
    return path


def _relabel(rows, mode):
    """Rows of one side of the held-out comparison as a mode of their own, paired by terrain."""
    return [{**row, 'mode': mode, 'terrain': row['terrain'].split('-', 2)[-1]} for row in rows]


def _summary(spec, history, best, best_values, train, default_rows, tuned_rows, train_default):
    metric, stat = spec.tune.metric, spec.tune.statistic
    comparison = paired(_relabel(tuned_rows, 'tuned') + _relabel(default_rows, 'default'),
                        metric, 'tuned', 'default', seed=spec.tune.seed)
    controller = run_controller_values(train[0].scenario.get('controller') or {})
    shipped = {'controller': controller,
               'follower': {**run_follower_values(controller),
                            **(train[0].scenario.get('follower') or {})}}
    defaults = {}
    for key in best_values:
        section, _, name = key.partition('.')
        defaults[key] = shipped[section][name]
    return {
        'campaign': spec.name, 'spec_hash': spec.spec_hash, 'mode': spec.tune.mode,
        'objective': f'{stat} of {metric}', 'trials': history,
        'best': {'trial': best.number, 'values': best_values, 'train_objective': best.value},
        'defaults': defaults,
        'train_default_objective': objective(spec, train_default),
        'held_out': {
            'runs': len(default_rows),
            'default_objective': objective(spec, default_rows),
            'tuned_objective': objective(spec, tuned_rows),
            'tuned_win_rate': None if comparison is None else comparison.win_rate,
            'tuned_win_ci': None if comparison is None else list(comparison.win_ci),
            'median_default': None if comparison is None else comparison.median_b,
            'median_tuned': None if comparison is None else comparison.median_a,
        },
    }


def _fmt(value):
    return 'n/a' if value is None or not math.isfinite(value) else f'{value:.4g}'


def _markdown(spec, summary):
    held = summary['held_out']
    best = summary['best']
    names = list(best['values'])
    lines = [f'# Tuning `{spec.name}`', '',
             f'Objective: {summary["objective"]}, mode `{summary["mode"]}`, minimised by '
             f'Optuna TPE (seed {spec.tune.seed}) over {len(summary["trials"])} trials on the '
             'training set; judged on the held-out set, whose terrains were never tuned on.', '',
             '| | ' + ' | '.join(f'`{n}`' for n in names) + ' | training objective | held-out '
             'objective |', '|---|' + '---|' * (len(names) + 2),
             '| shipped defaults | ' + ' | '.join(f'{summary["defaults"][n]:.4g}' for n in names)
             + f' | {_fmt(summary["train_default_objective"])} | '
             f'{_fmt(held["default_objective"])} |',
             f'| tuned (trial {best["trial"]}) | '
             + ' | '.join(f'{best["values"][n]:.4g}' for n in names)
             + f' | {_fmt(best["train_objective"])} | {_fmt(held["tuned_objective"])} |', '']
    if held['tuned_win_rate'] is not None:
        lines.append(f'On the {held["runs"]} held-out runs the tuned values beat the defaults '
                     f'in {100 * held["tuned_win_rate"]:.0f} % of the pairs (95 % CI '
                     f'{100 * held["tuned_win_ci"][0]:.0f}-{100 * held["tuned_win_ci"][1]:.0f} '
                     f'%, bootstrap over terrains); median {_fmt(held["median_tuned"])} against '
                     f'{_fmt(held["median_default"])}.')
    lines += ['', '## Trials', '', '| trial | ' + ' | '.join(f'`{n}`' for n in names)
              + ' | objective |', '|---|' + '---|' * (len(names) + 1)]
    for entry in summary['trials']:
        cells = [f'{entry[n]:.4g}' if isinstance(entry.get(n), float) else str(entry.get(n))
                 for n in names]
        note = entry.get('refused')
        lines.append(f'| {entry["trial"]} | ' + ' | '.join(cells) + ' | '
                     + (f'refused: {note}' if note else _fmt(entry['objective'])) + ' |')
    return '\n'.join(lines)
