"""``comfusion run`` orchestration: plan the trials, run them, report progress, summarise.

Kept out of cli.py so that the command stays "parse, call, print"; kept out of batch.py so that
the worker machinery prints nothing.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass

import click

from ..errors import ComfusionError
from .batch import TaskResult, expand_inputs, is_up_to_date, plan_tasks, run_tasks

__all__ = ["RunControls", "run_command"]


@dataclass(frozen=True)
class RunControls:
    """How ``comfusion run`` runs (not what it computes: that is ``Options``)."""

    jobs: int | None = None  # worker processes; None: the CPU count
    dask_address: str | None = None
    overwrite: bool = False
    quiet: bool = False
    log_json: str | None = None


def _line(result: TaskResult) -> str:
    if result.status == "failed":
        return f"FAILED {result.error}"
    if result.status == "skipped":
        return f"skipped {result.file}: output up to date ({result.output})"
    mass = f"{result.mass_kg:.1f} kg ({result.mass_source})" if result.mass_kg else "no mass"
    return (
        f"done {result.file}: {result.frames} frames, {mass}, contact {result.contact_pct:.0f} %, "
        f"wrench complete {result.wrench_complete_pct:.0f} %, {result.method}"
        + (f" -> {result.output}" if result.output else "")
    )


def run_command(inputs, output, fmt: str, options, controls: RunControls) -> int:
    """Run the trials with ``options`` (``comfusion.options.Options``); returns the exit status
    (0 all done or up to date, 1 some failed)."""
    trials = expand_inputs(inputs)
    if not trials:
        raise ComfusionError("no C3D trials found in " + " ".join(inputs))
    tasks, study = plan_tasks(trials, output, fmt, options)
    quiet = controls.quiet
    jobs = controls.jobs or os.cpu_count() or 1
    log = open(controls.log_json, "a") if controls.log_json else None  # noqa: SIM115
    results: list[TaskResult] = []
    to_run = []
    for task in tasks:
        if not controls.overwrite and is_up_to_date(task):
            results.append(TaskResult(str(task.trial), "skipped", output=str(task.output)))
        else:
            to_run.append(task)
    show_bar = not quiet and sys.stderr.isatty() and len(to_run) > 1
    bar = (
        click.progressbar(length=len(to_run), label="trials", file=sys.stderr) if show_bar else None
    )
    for skipped in results:
        if not quiet:
            click.echo(_line(skipped), err=True)
        if log:
            log.write(json.dumps(skipped.log_record()) + "\n")
    study_estimates = []

    def on_result(result: TaskResult) -> None:
        results.append(result)
        if result.stdout_text is not None:
            click.echo(result.stdout_text, nl=False)
            result.stdout_text = None
        if result.estimate is not None:
            study_estimates.append((result.estimate, tasks[0].fingerprint))
            result.estimate = None
            result.output = str(study)
        if log:
            log.write(json.dumps(result.log_record()) + "\n")
            log.flush()
        if bar is not None:
            bar.update(1)
        if not quiet or result.status == "failed":
            click.echo(("\n" if bar is not None else "") + _line(result), err=True)
        if not quiet:
            for warning in result.warnings:
                click.echo(f"comfusion: warning: {warning}", err=True)

    try:
        if bar is not None:
            with bar:
                run_tasks(to_run, jobs, on_result, controls.dask_address)
        else:
            run_tasks(to_run, jobs, on_result, controls.dask_address)
    finally:
        if study is not None and study_estimates:
            from ..results import write_hdf5

            write_hdf5(study_estimates, study, fresh=controls.overwrite)
        if log:
            log.close()
    failed = [r for r in results if r.status == "failed"]
    done = sum(r.status == "done" for r in results)
    skipped = sum(r.status == "skipped" for r in results)
    if not quiet or failed:
        summary = f"{done} done, {skipped} skipped (up to date), {len(failed)} failed"
        click.echo(f"comfusion: {summary}" + (f"; written to {study}" if study else ""), err=True)
        for result in failed:
            click.echo(f"  failed: {result.error}", err=True)
    return 1 if failed else 0
