"""Campaigns: the controller judged over distributions of terrain, sensors and gains.

A campaign spec (``config/campaigns/*.yaml``, :mod:`.spec`) describes a distribution of
closed-loop runs; :mod:`.plan` samples it into runs (deterministically, :mod:`.values`,
:mod:`.terrain`) and writes each as a plain scenario file; an executor (:mod:`.executors`,
:mod:`.ray_executor`) runs them, each in a worker process of its own (:mod:`.worker`) through
one adapter (:mod:`.runner`); :mod:`.store` keeps the results (``runs.parquet``, resumable),
:mod:`.report` writes ``report.md`` and :mod:`.tune` searches gains with Optuna. Command line:
:mod:`.cli` (``scripts/run.sh campaign ...``); format and usage: ``docs/campaigns.md``.

Off-rover tooling only: nothing on the rover side imports this package (``.importlinter``).
"""
