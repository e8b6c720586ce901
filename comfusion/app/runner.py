"""``comfusion run`` orchestration: plan the trials, run them, report progress, summarise.

Kept out of cli.py so that the command stays "parse, call, print"; kept out of batch.py so that
the worker machinery prints nothing.

The terminal: one progress line at the bottom (tqdm, only when stderr is a terminal and more
than one trial runs; imported only then), the per-trial lines printed above it; ``quiet`` keeps
only errors, ``verbose`` adds each trial's notes and time. The ``--log-json`` log gets every
record and warning whatever the verbosity, one complete line at a time.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import click

from ..errors import ComfusionError
from .batch import TaskResult, expand_inputs, is_up_to_date, plan_tasks, run_tasks

__all__ = ["STDIN", "RunControls", "read_input_list", "run_command"]

# Input names that mean "read the trial paths from standard input"; @FILE reads them from FILE.
STDIN = ("-", "@-")


@dataclass(frozen=True)
class RunControls:
    """How ``comfusion run`` runs (not what it computes: that is ``Options``)."""

    jobs: int | None = None  # worker processes; None: the CPU count
    dask_address: str | None = None
    overwrite: bool = False
    quiet: bool = False  # errors only (the log keeps everything)
    verbose: bool = False  # also each trial's notes and time
    log_json: str | None = None


class StdoutClosed(Exception):
    """The reader of standard output went away (a closed pipe)."""


def read_input_list(inputs, stdin=None) -> list[str]:
    """The inputs with ``-``/``@-`` replaced by the paths read from standard input and ``@FILE``
    by those in FILE: one per line, blank lines and ``#`` comments skipped."""
    expanded: list[str] = []
    for item in inputs:
        if item in STDIN:
            lines = (stdin or sys.stdin).read().splitlines()
        elif item.startswith("@") and len(item) > 1:
            try:
                lines = Path(item[1:]).read_text().splitlines()
            except OSError as error:
                cause = f"cannot read the list of trials: {error.strerror}"
                raise ComfusionError(cause, item[1:]) from None
        else:
            expanded.append(item)
            continue
        expanded += [s.strip() for s in lines if s.strip() and not s.lstrip().startswith("#")]
    return expanded


class _JsonLog:
    """The ``--log-json`` file: one complete JSON line per record, written straight to the file
    (no buffer to lose); a write that fails (a full disk) is cut back to the last whole line and
    stops the batch with a one-line error."""

    def __init__(self, path: str | None):
        self.path = path
        self._fd = None
        if path:
            try:
                self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
            except OSError as error:
                raise ComfusionError(f"cannot open the log: {error.strerror}", path) from None

    def write(self, record: dict) -> None:
        if self._fd is None:
            return
        line = (json.dumps(record) + "\n").encode()
        size = os.fstat(self._fd).st_size
        try:
            written = os.write(self._fd, line)
            if written != len(line):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        except OSError as error:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, size)
            raise ComfusionError(
                f"cannot write the log: {error.strerror} (the batch stopped; the records "
                "before are kept)",
                self.path,
            ) from None

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class _Terminal:
    """What the user sees on stderr: lines above one progress line at the bottom."""

    def __init__(self, n_to_run: int, controls: RunControls):
        self.quiet, self.verbose = controls.quiet, controls.verbose
        self.bar = None
        if not self.quiet and n_to_run > 1 and sys.stderr.isatty():
            from tqdm import tqdm  # only here: no cost when no bar is shown

            self.bar = tqdm(
                total=n_to_run,
                unit="trial",
                file=sys.stderr,
                smoothing=0.0,  # the rate since the start: results arrive in bursts per worker
                dynamic_ncols=True,
                leave=False,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]",
            )

    def line(self, text: str, always: bool = False) -> None:
        if self.quiet and not always:
            return
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            click.echo(text, err=True)

    def advance(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _line(result: TaskResult, verbose: bool = False) -> str:
    if result.status == "failed":
        return f"FAILED {result.error}"
    if result.status == "skipped":
        return f"skipped {result.file}: output up to date ({result.output})"
    mass = f"{result.mass_kg:.1f} kg ({result.mass_source})" if result.mass_kg else "no mass"
    text = (
        f"done {result.file}: {result.frames} frames, {mass}, contact {result.contact_pct:.0f} %, "
        f"wrench complete {result.wrench_complete_pct:.0f} %, {result.method}"
        + (f" -> {result.output}" if result.output else "")
    )
    if verbose:
        text += f" ({result.seconds:.2f} s)" if result.seconds is not None else ""
        text += "".join(f"\n  note: {note}" for note in result.notes)
    return text


def _write_stdout(text: str) -> None:
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        raise StdoutClosed from None


def _plan(inputs, output, fmt, options, controls):
    trials = expand_inputs(read_input_list(inputs))
    if not trials:
        raise ComfusionError("no C3D trials found in " + " ".join(inputs))
    if options.save_calibration and len(trials) > 1:
        raise ComfusionError(f"--save-calibration keeps one trial's calibration, not {len(trials)}")
    tasks, study = plan_tasks(trials, output, fmt, options)
    groups = None
    if study is not None and not controls.overwrite:
        from ..results.hdf5_writer import current_groups

        groups = current_groups(study)
    skipped, to_run = [], []
    for task in tasks:
        if not controls.overwrite and is_up_to_date(task, study, groups):
            output_name = task.output or study
            skipped.append(TaskResult(str(task.trial), "skipped", output=str(output_name)))
        else:
            to_run.append(task)
    return tasks, study, skipped, to_run


def run_command(inputs, output, fmt: str, options, controls: RunControls) -> int:
    """Run the trials with ``options`` (``comfusion.options.Options``); returns the exit status
    (0 all done or up to date, 1 some failed or an output could not be written, 141 when
    standard output was closed by its reader)."""
    tasks, study, results, to_run = _plan(inputs, output, fmt, options, controls)
    jobs = controls.jobs or os.cpu_count() or 1
    log = _JsonLog(controls.log_json)
    terminal = _Terminal(len(to_run), controls)
    study_estimates = []
    stopped: str | None = None
    study_written = True

    def on_result(result: TaskResult) -> None:
        results.append(result)
        if result.stdout_text is not None:
            text, result.stdout_text = result.stdout_text, None
            _write_stdout(text)
        if result.estimate is not None:
            study_estimates.append((result.estimate, tasks[0].fingerprint))
            result.estimate = None
            result.output = str(study)
        log.write(result.log_record())
        terminal.advance()
        terminal.line(_line(result, controls.verbose), always=result.status == "failed")
        if not controls.quiet:
            for warning in result.warnings:
                terminal.line(f"comfusion: warning: {warning}")

    try:
        for skipped in results:
            terminal.line(_line(skipped))
            log.write(skipped.log_record())
        run_tasks(to_run, jobs, on_result, controls.dask_address)
    except StdoutClosed:
        from .cli import EXIT_BROKEN_PIPE, silence_stdout

        silence_stdout()
        return EXIT_BROKEN_PIPE
    except ComfusionError as error:  # the log could not be written: stop, keep what was done
        stopped = str(error)
    finally:
        terminal.close()
        try:
            if study is not None and study_estimates:
                _write_study(study_estimates, study, terminal)
        except ComfusionError as error:
            stopped, study_written = stopped or str(error), False
        finally:
            log.close()
    return _summarise(results, study if study_written else None, controls, stopped)


def _write_study(estimates, study: Path, terminal: _Terminal) -> None:
    from ..results import write_hdf5

    def waiting() -> None:
        terminal.line(f"comfusion: waiting for another comfusion run writing {study}")

    try:
        write_hdf5(estimates, study, on_wait=waiting)
    except TimeoutError as error:  # another writer held the lock for too long
        raise ComfusionError(str(error)) from None
    except OSError as error:
        raise ComfusionError(
            f"cannot write the study: {error.strerror or error} (the previous file is unchanged)",
            study,
        ) from None


def _summarise(results, study, controls: RunControls, stopped: str | None) -> int:
    failed = [r for r in results if r.status == "failed"]
    done = sum(r.status == "done" for r in results)
    skipped = sum(r.status == "skipped" for r in results)
    if not controls.quiet or failed or stopped:
        summary = f"{done} done, {skipped} skipped (up to date), {len(failed)} failed"
        click.echo(f"comfusion: {summary}" + (f"; written to {study}" if study else ""), err=True)
        for result in failed:
            click.echo(f"  failed: {result.error}", err=True)
    if stopped:
        click.echo(f"comfusion: error: {stopped}", err=True)
    return 1 if failed or stopped else 0
