"""Many trials: input expansion, output planning, reruns, and isolated parallel workers.

A trial is processed in a worker process (or a Dask worker); whatever goes wrong there — a bad
file, a missing marker, even a crash of the C3D library — becomes one failed result with a
one-line reason, and the other trials go on. Outputs are written atomically by the writers.
"""

from __future__ import annotations

import concurrent.futures as futures
import dataclasses
import glob
import hashlib
import json
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from ..errors import ComfusionError
from ..results.contract import output_name, sidecar_path

__all__ = [
    "Task",
    "TaskResult",
    "expand_inputs",
    "plan_tasks",
    "process_task",
    "run_tasks",
    "settings_fingerprint",
]


@dataclass(frozen=True)
class Task:
    """One trial to process and where its result goes."""

    trial: Path
    output: Path | None  # None: stdout (csv) or the shared HDF5 file (written by the parent)
    fmt: str
    options: object  # pipeline.Options (kept untyped so this module imports fast)
    fingerprint: str
    return_estimate: bool = False  # HDF5: the parent writes the groups


@dataclass
class TaskResult:
    """What happened to one trial (one JSON line of --log-json)."""

    file: str
    status: str  # "done", "skipped", "failed"
    output: str | None = None
    frames: int | None = None
    mass_kg: float | None = None
    mass_source: str | None = None
    contact_pct: float | None = None
    wrench_complete_pct: float | None = None
    reconstruction: dict | None = None  # markers, frames, longest stretch... (provenance's)
    method: str | None = None
    events: int | None = None  # gait events found (the file's, else detected)
    seconds: float | None = None
    error: str | None = None
    warnings: list[str] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)  # the run's notes (-V, the log)
    estimate: object | None = None  # only when the parent must write it
    stdout_text: str | None = None  # the CSV for -o -, written by the parent

    def log_record(self) -> dict:
        """JSON-ready record (without the arrays)."""
        record = dataclasses.asdict(self)
        record.pop("estimate")
        record.pop("stdout_text")
        return record


def settings_fingerprint(options) -> str:
    """Short hash of the settings and the comfusion version: reruns with the same fingerprint
    and an output newer than the trial are skipped."""
    from .. import __version__

    payload = json.dumps(
        {"version": __version__, **dataclasses.asdict(options)}, sort_keys=True, default=str
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def _is_c3d(path: Path) -> bool:
    return path.suffix.lower() == ".c3d" and not path.name.lower().endswith(".com.c3d")


def _trials_in(folder: Path) -> list[Path]:
    """The C3D trials under ``folder`` (recursively, sorted). Symbolic links to folders are not
    followed (a loop or a second copy of a session) and dangling links are skipped; each is
    named in one warning line."""
    import warnings

    from ..errors import DataWarning

    trials = []
    for root, folders, files in os.walk(folder):
        for name in sorted(folders):
            if os.path.islink(os.path.join(root, name)):
                warnings.warn(
                    f"{os.path.join(root, name)}: a symbolic link to a folder, not followed",
                    DataWarning,
                    stacklevel=2,
                )
        for name in files:
            path = Path(root, name)
            if not _is_c3d(path):
                continue
            if path.is_symlink() and not path.exists():
                warnings.warn(
                    f"{path}: a dangling symbolic link, skipped", DataWarning, stacklevel=2
                )
            elif path.is_file():
                trials.append(path)
    return sorted(trials)


def expand_inputs(inputs: Iterable[str]) -> list[tuple[Path, Path]]:
    """Files, folders (searched recursively for ``*.c3d``, any case) and glob patterns ->
    (trial, path relative to its input root) pairs, in a stable order without duplicates.
    A path that does not exist is kept, so that it fails with its own one-line error."""
    found: list[tuple[Path, Path]] = []
    seen: set[Path] = set()

    def add(path: Path, relative: Path) -> None:
        key = path.resolve()
        if key not in seen:
            seen.add(key)
            found.append((path, relative))

    for item in inputs:
        path = Path(item)
        if path.is_dir():
            for trial in _trials_in(path):
                add(trial, trial.relative_to(path))
        elif glob.has_magic(item):
            base = Path(item.split("*")[0].split("?")[0].split("[")[0])
            base = base if base.is_dir() else base.parent
            matches = sorted(Path(m) for m in glob.glob(item, recursive=True))
            for trial in (m for m in matches if m.is_file() and _is_c3d(m)):
                try:
                    add(trial, trial.relative_to(base))
                except ValueError:
                    add(trial, Path(trial.name))
        else:
            add(path, Path(path.name))
    return found


def plan_tasks(
    trials: list[tuple[Path, Path]], output: str | None, fmt: str, options
) -> tuple[list[Task], Path | None]:
    """Decide where each trial's result goes. Returns the tasks and, for HDF5 into one file,
    that file (the parent process writes it).

    - no ``-o``: beside each trial (``trial.com.csv``, ``.com.h5``, ``.com.c3d``);
    - ``-o -``: standard output (CSV, one trial);
    - ``-o DIR/`` (trailing slash or an existing folder): one file per trial in DIR, keeping the
      input folder structure;
    - ``-o FILE``: one trial's file, or for HDF5 one study file with a group per trial.
    """
    fingerprint = settings_fingerprint(options)
    if output == "-":
        if fmt != "csv":
            raise ComfusionError("-o - (standard output) needs --format csv")
        if len(trials) != 1:
            raise ComfusionError(f"-o - writes one trial, {len(trials)} were given")
        return [Task(trials[0][0], None, fmt, options, fingerprint)], None
    is_dir = output is not None and (output.endswith(("/", os.sep)) or Path(output).is_dir())
    if output is not None and not is_dir and fmt == "hdf5":
        study = Path(output)
        return [
            Task(t, None, fmt, options, fingerprint, return_estimate=True) for t, _ in trials
        ], study
    if output is not None and not is_dir and len(trials) > 1:
        raise ComfusionError(
            f"-o {output} names one file but {len(trials)} trials were given; "
            "use -o DIR/ (or --format hdf5 for one study file)"
        )
    tasks = []
    for trial, relative in trials:
        if output is None:
            destination = trial.parent / output_name(trial.name, fmt)
        elif is_dir:
            destination = Path(output) / output_name(relative, fmt)
        else:
            destination = Path(output)
        tasks.append(Task(trial, destination, fmt, options, fingerprint, fmt == "hdf5"))
    return tasks, None


def is_up_to_date(task: Task, study: Path | None = None, groups: dict | None = None) -> bool:
    """An output made with the same settings fingerprint from the trial as it is now: for CSV
    and C3D a sidecar record and an output newer than the trial; for HDF5 (a file per trial, or
    the group of ``study``) the group's fingerprint and its source's mtime (or SHA-256).
    ``groups`` (``results.hdf5_writer.current_groups`` of the file) saves reading it again."""
    if not task.trial.exists():
        return False
    if task.fmt == "hdf5":
        return _group_is_current(task, task.output or study, groups)
    if task.output is None or not task.output.exists():
        return False
    sidecar = sidecar_path(task.output)
    try:
        record = json.loads(sidecar.read_text())
    except (OSError, ValueError):
        return False
    newer = task.output.stat().st_mtime >= task.trial.stat().st_mtime
    return newer and record.get("fingerprint") == task.fingerprint


def _group_is_current(task: Task, file: Path | None, groups: dict | None) -> bool:
    if file is None:
        return False
    if groups is None:
        from ..results.hdf5_writer import current_groups

        groups = current_groups(file)
    record = groups.get(str(task.trial))
    if not record or record.get("fingerprint") != task.fingerprint:
        return False
    if record.get("source_mtime_ns") == task.trial.stat().st_mtime_ns:
        return True
    from .._shared.files import file_sha256

    return record.get("source_sha256") == file_sha256(task.trial)


def _summary(task: Task, estimate, seconds: float) -> TaskResult:
    import numpy as np

    return TaskResult(
        file=str(task.trial),
        status="done",
        output=str(task.output) if task.output else None,
        frames=estimate.n_frames,
        mass_kg=None if estimate.mass_kg is None else round(estimate.mass_kg, 3),
        mass_source=estimate.mass_source,
        contact_pct=round(100 * float(np.mean(estimate.contact)), 1),
        wrench_complete_pct=round(100 * float(np.mean(estimate.wrench_complete)), 1),
        reconstruction=estimate.reconstruction,
        method=estimate.options.method,
        events=len(estimate.events),
        seconds=round(seconds, 3),
    )


def process_task(task: Task) -> TaskResult:
    """Estimate one trial and write its output; never raises for a bad trial."""
    import warnings

    from ..errors import DataWarning

    start = time.perf_counter()
    try:
        from ..pipeline import estimate
        from ..results import csv_text, write_estimate

        text = None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", DataWarning)
            result_estimate = estimate(task.trial, task.options)
            if task.options.save_calibration:
                from ..results.provenance import write_calibration

                write_calibration(result_estimate, task.options.save_calibration)
            if task.output is None and not task.return_estimate:
                text = csv_text(result_estimate)  # -o -: the parent writes it to its stdout
            elif task.output is not None:
                write_estimate(result_estimate, task.output, task.fmt, task.fingerprint)
        result = _summary(task, result_estimate, time.perf_counter() - start)
        result.stdout_text = text
        result.notes = [" ".join(str(note).split()) for note in result_estimate.notes]
        if task.return_estimate and task.output is None:
            result.estimate = result_estimate
        result.warnings = [
            " ".join(str(w.message).split()) for w in caught if issubclass(w.category, DataWarning)
        ]
        return result
    except ComfusionError as error:
        message = str(error.with_path(task.trial))
    except MemoryError:
        message = f"{task.trial}: out of memory"
    except OSError as error:  # a full disk, a read-only folder: say which output
        message = _os_error_message(task, error)
    except Exception as error:  # a bug or a library failure: still one line
        message = f"{task.trial}: unexpected {type(error).__name__}: {error}"
    return TaskResult(
        file=str(task.trial),
        status="failed",
        error=" ".join(message.split()),
        seconds=round(time.perf_counter() - start, 3),
    )


def _os_error_message(task: Task, error: OSError) -> str:
    import errno

    cause = error.strerror or str(error)
    full = error.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG)
    if task.output is not None and (
        full or str(error.filename or "").startswith(str(task.output.parent))
    ):
        return f"{task.trial}: cannot write {task.output}: {cause}"
    return f"{task.trial}: {cause}" + (f" ({error.filename})" if error.filename else "")


def _crashed(task: Task, detail: str) -> TaskResult:
    from ..io.reader import native_crash_report  # what the C3D library said before it died

    said = native_crash_report(task.trial)
    return TaskResult(
        file=str(task.trial),
        status="failed",
        error=f"{task.trial}: the worker process died while reading it ({detail})"
        + (f"; the C3D library said: {said}" if said else ""),
    )


def run_tasks(
    tasks: list[Task],
    jobs: int,
    on_result: Callable[[TaskResult], None],
    dask_address: str | None = None,
    worker: Callable[[Task], TaskResult] | None = None,
) -> None:
    """Run ``process_task`` over ``tasks`` and report each result through ``on_result`` (in the
    parent, in completion order).

    Trials run in worker processes, at most ``jobs`` at a time (one trial too: the command line
    process never imports the science stack, so a worker costs it little, and a crash of the C3D
    library then still ends as a one-line error):
    a worker that dies (a segmentation fault in a C library, killed by the OS) breaks the pool;
    the trials that were in flight are then rerun one at a time in fresh single-worker pools, so
    that exactly the trial that kills its worker is reported as failed, and the rest go on.
    ``worker`` replaces :func:`process_task` (a module-level function, for tests and tools).
    """
    worker = worker or process_task
    if dask_address:
        _run_on_dask(tasks, dask_address, on_result, worker)
    else:
        _run_in_pool(tasks, max(1, min(jobs, len(tasks))), on_result, worker)


def _pool(jobs: int, context) -> futures.ProcessPoolExecutor:
    """Workers that end when the batch dies (``lifeline``)."""
    from .lifeline import worker_started

    return futures.ProcessPoolExecutor(jobs, mp_context=context, initializer=worker_started)


def _run_alone(task: Task, context, worker) -> TaskResult:
    with _pool(1, context) as pool:
        started = time.monotonic()
        try:
            return pool.submit(worker, task).result(timeout=_time_limit(task))
        except futures.process.BrokenProcessPool as error:
            return _crashed(task, str(error) or "crashed")
        except futures.TimeoutError:
            for process in list(getattr(pool, "_processes", {}).values()):
                process.kill()
            return _timed_out(task, time.monotonic() - started)


# A trial that takes longer than this in its worker is stopped and reported (a corrupted file
# can make the C3D library loop or allocate for minutes): a base plus a generous time per MB
# (a 10-minute trial of 60 MB takes about 10 s).
TASK_TIMEOUT_BASE_S = 120.0
TASK_TIMEOUT_PER_MB_S = 20.0


def _time_limit(task: Task) -> float:
    try:
        size_mb = task.trial.stat().st_size / 1e6
    except OSError:
        size_mb = 0.0
    return TASK_TIMEOUT_BASE_S + TASK_TIMEOUT_PER_MB_S * size_mb


# What a worker imports to process a trial: loaded once in the fork server, so that every
# worker forked from it starts with them (a batch then pays the imports once, not per worker).
_WORKER_MODULES = [
    "comfusion.app.lifeline",  # first: the fork server watches the batch from the start
    "ezc3d",
    "comfusion.app.batch",
    "comfusion.pipeline",
    "comfusion.body",
    "comfusion.fusion",
    "comfusion.results.writers",
]


# A trial's linear algebra is small: BLAS thread pools in every worker would only fight over
# the cores the workers already fill (measured: --jobs 2 went from 1.2x to 1.8x --jobs 1).
_SINGLE_THREADED = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _worker_context():
    """The multiprocessing context of the workers: a fork server that has imported what a
    worker needs (spawn on Windows, which has no fork), with single-threaded BLAS unless the
    user set the thread counts."""
    import multiprocessing

    from .lifeline import BATCH_PID_VARIABLE

    for name in _SINGLE_THREADED:
        os.environ.setdefault(name, "1")
    os.environ[BATCH_PID_VARIABLE] = str(os.getpid())  # the fork server and workers watch it
    if os.name == "nt":
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(_WORKER_MODULES)
    return context


def _run_in_pool(tasks: list[Task], jobs: int, on_result, worker) -> None:
    import collections

    context = _worker_context()
    queue = collections.deque(tasks)
    while queue:
        suspects: list[Task] = []
        with _pool(jobs, context) as pool:
            in_flight: dict[futures.Future, tuple[Task, float]] = {}
            while (queue or in_flight) and not suspects:
                while queue and len(in_flight) < jobs:
                    task = queue.popleft()
                    in_flight[pool.submit(worker, task)] = (task, time.monotonic())
                done, _ = futures.wait(in_flight, timeout=1.0, return_when=futures.FIRST_COMPLETED)
                for future in done:
                    task, _ = in_flight.pop(future)
                    try:
                        on_result(future.result())
                    except futures.process.BrokenProcessPool:
                        suspects.append(task)
                late = [
                    f
                    for f, (t, started) in in_flight.items()
                    if time.monotonic() - started > _time_limit(t)
                ]
                if late:
                    # stop the workers (the only way to interrupt one); the late trials fail,
                    # the others in flight go back to the queue, blameless
                    for process in list(getattr(pool, "_processes", {}).values()):
                        process.kill()
                    for future in late:
                        task, started = in_flight.pop(future)
                        on_result(_timed_out(task, time.monotonic() - started))
                    queue.extendleft(t for t, _ in reversed(list(in_flight.values())))
                    in_flight.clear()
                    break
            suspects.extend(t for t, _ in in_flight.values())
        for task in suspects:  # alone, so that a crash is pinned on the trial that caused it
            on_result(_run_alone(task, context, worker))


def _timed_out(task: Task, seconds: float) -> TaskResult:
    return TaskResult(
        file=str(task.trial),
        status="failed",
        error=f"{task.trial}: stopped after {seconds:.0f} s (the C3D library did not finish)",
        seconds=round(seconds, 3),
    )


def _run_on_dask(tasks: list[Task], address: str, on_result, worker) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ComfusionError(
            "--dask needs the optional extra: pip install 'comfusion[dask]'"
        ) from None
    try:
        client = Client(address, timeout="10s")
    except OSError as error:
        raise ComfusionError(f"cannot reach the Dask scheduler at {address}: {error}") from None
    with client:
        submitted = {client.submit(worker, task, pure=False): task for task in tasks}
        for future in as_completed(submitted):
            task = submitted[future]
            try:
                on_result(future.result())
            except Exception as error:  # KilledWorker and friends: the trial killed its worker
                on_result(_crashed(task, f"{type(error).__name__}: {error}"))
