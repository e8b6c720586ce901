"""Command-line interface (click): parse, call the library, print. No science here.

Heavy modules (numpy, scipy, ezc3d, pandas, h5py) are imported inside the commands so that
``comfusion --help`` stays fast.
"""

from __future__ import annotations

import functools
import json
import sys
import traceback
import warnings

import click

from ..errors import ComfusionError, DataWarning


def _one_line_warnings(message, category, filename, lineno, file=None, line=None) -> None:
    """Data warnings as one line on stderr, without Python's source-location noise."""
    prefix = "warning" if issubclass(category, DataWarning) else category.__name__
    click.echo(f"comfusion: {prefix}: {' '.join(str(message).split())}", err=True)


EXIT_BROKEN_PIPE = 128 + 13  # as a shell reports a program stopped by SIGPIPE


def silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's exit flush does not complain."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


def _handles_errors(command):
    """Turn a ComfusionError (or any crash) into one line on stderr and exit status 1.

    With ``--debug`` the traceback is printed too.
    """

    @functools.wraps(command)
    def wrapper(*args, debug: bool = False, **kwargs):
        warnings.showwarning = _one_line_warnings
        try:
            return command(*args, **kwargs)
        except ComfusionError as error:
            if debug:
                traceback.print_exc()
            click.echo(f"comfusion: error: {error}", err=True)
            sys.exit(1)
        except BrokenPipeError:  # the reader of our stdout went away (`| head`): end quietly
            silence_stdout()
            sys.exit(EXIT_BROKEN_PIPE)
        except (KeyboardInterrupt, click.exceptions.Exit, click.ClickException):
            raise
        except Exception as error:  # a bug or a library crash: still one line
            if debug:
                traceback.print_exc()
            click.echo(
                f"comfusion: error: unexpected {type(error).__name__}: {error}"
                + ("" if debug else " (run with --debug for the traceback)"),
                err=True,
            )
            sys.exit(1)

    return click.option("--debug", is_flag=True, help="Print tracebacks of errors.")(wrapper)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="comfusion")
def main() -> None:
    """comfusion: whole-body centre of mass from C3D trials (kinematics fused with force plates)."""


@main.command()
@click.argument("trial", type=click.Path(dir_okay=False, path_type=str))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of text.")
@_handles_errors
def inspect(trial: str, as_json: bool) -> None:
    """Show what a C3D trial holds: rates, markers and gaps, plates, vertical axis, subject.

    Exits with status 1 (after the description) when the file's force plates cannot be used.
    """
    from .inspection import describe_trial, format_description

    description = describe_trial(trial)
    if as_json:
        click.echo(json.dumps(description, indent=2, allow_nan=False))
    else:
        click.echo(format_description(description))
    if description["plate_error"]:
        raise ComfusionError(description["plate_error"], trial)


@main.command()
@click.argument("name", type=click.Choice(["dumas", "deleva"]), default="dumas")
@click.option("--sex", type=click.Choice(["male", "female"]), default="male", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print the table as JSON.")
@_handles_errors
def tables(name: str, sex: str, as_json: bool) -> None:
    """Print an anthropometric table (Dumas 2007 or de Leva 1996) with its citation."""
    from ..body.tables import format_table, load_table, table_as_dict

    table = load_table(name, sex)
    if as_json:
        click.echo(json.dumps(table_as_dict(table), indent=2, allow_nan=False))
    else:
        click.echo(format_table(table), nl=False)


def _click_option(spec, hints, flag: str, help_text: str, choices=None) -> click.Option:
    """A click option for one dataclass field: its type from the annotation (``X | None``
    unwrapped), a flag for booleans, choices when given; unset options stay None."""
    import typing

    kinds = typing.get_args(hints[spec.name]) or (hints[spec.name],)
    kind = next(k for k in kinds if k is not type(None))
    if kind is bool:
        return click.Option([f"{flag}/--no-{flag[2:]}", spec.name], default=None, help=help_text)
    kind = click.Choice(list(choices)) if choices else kind
    return click.Option([flag, spec.name], type=kind, default=None, help=help_text)


def _run_params() -> list[click.Option]:
    """One option per ``Options`` field, from the field's SettingInfo: flag, choices, unit, help
    and default come from ``comfusion.options`` alone."""
    import dataclasses
    import typing

    from ..options import Options, setting_info

    hints = typing.get_type_hints(Options)
    params = []
    for spec in dataclasses.fields(Options):
        info = setting_info(spec.name)
        text = info.help + (f" [{info.unit}]" if info.unit else "")
        if spec.default is not None and spec.default is not False and "[default" not in text:
            text += f" [default: {spec.default}]"
        params.append(_click_option(spec, hints, info.flag, text, info.choices))
    return params


class _LazyOptionsCommand(click.Command):
    """A command whose options are built when first needed (from a dataclass), so that
    ``comfusion --help`` does not import what they describe."""

    def __init__(self, *args, params_factory, **kwargs):
        super().__init__(*args, **kwargs)
        self._params_factory = params_factory
        self._built = False

    def get_params(self, ctx):
        if not self._built:
            self.params[:0] = self._params_factory()
            self._built = True
        return super().get_params(ctx)


@main.command(cls=_LazyOptionsCommand, params_factory=_run_params)
@click.argument("inputs", nargs=-1, required=True)
@click.option("-o", "--output", help="Output file, DIR/ (one file per trial), or - (stdout).")
@click.option(
    "--format", "fmt", type=click.Choice(["csv", "hdf5", "c3d"]), default="csv", show_default=True
)
@click.option("--jobs", type=int, default=None, help="Worker processes [default: CPU count].")
@click.option("--dask", "dask_address", help="Submit to a Dask scheduler at this address.")
@click.option("--overwrite", is_flag=True, help="Redo trials whose output is up to date.")
@click.option(
    "-q", "--quiet", is_flag=True, help="Errors only: no progress line, trial lines or warnings."
)
@click.option(
    "-V", "--verbose", is_flag=True, help="Also each trial's notes (fallbacks, zeroing) and time."
)
@click.option(
    "--log-json", type=click.Path(dir_okay=False), help="One JSON line per trial (all warnings)."
)
@_handles_errors
def run(
    inputs, output, fmt, jobs, dask_address, overwrite, quiet, verbose, log_json, **settings
) -> None:
    """Estimate the centre of mass of C3D trials (files, folders, globs) and write the results.

    INPUTS are C3D files, folders (searched recursively) or glob patterns; - or @- reads trial
    paths from standard input and @FILE from FILE, one per line.

    Exit status: 0 when every trial was done (or was up to date), 1 when some trial failed (the
    others are still written; a summary says which and why) or an output could not be written,
    2 for a usage error, 141 when standard output was closed by its reader.
    """
    from ..options import Options
    from .runner import RunControls, run_command

    if quiet and verbose:
        raise click.UsageError("--quiet and --verbose exclude each other")
    options = Options(**{name: value for name, value in settings.items() if value is not None})
    controls = RunControls(
        jobs=jobs,
        dask_address=dask_address,
        overwrite=overwrite,
        quiet=quiet,
        verbose=verbose,
        log_json=log_json,
    )
    sys.exit(run_command(inputs, output, fmt, options, controls))


@main.command()
@click.argument("results", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="HTML file.")
@click.option("--title", help="Title of the report.")
@_handles_errors
def report(results, output, title) -> None:
    """Write a self-contained HTML report of result files (CSV or HDF5) or folders of them."""
    from .report import build_report

    summary = build_report(list(results), output, title=title)
    click.echo(
        f"comfusion: report of {summary.n_trials} trial(s), {summary.figures} figures -> "
        f"{summary.output}",
        err=True,
    )


_UNIT_SUFFIXES = ("_m_s", "_hz", "_kg", "_nm", "_s", "_m", "_n")
_SIMULATE_NAMES = {"write_processing": "subject-data", "body_mass_kg": "mass"}


def _simulate_params() -> list[click.Option]:
    """One option per SimulationConfig field, read from the dataclass so that the CLI never
    drifts from it: the name drops the unit suffix, the help states the unit; unset options
    keep the config's (scenario) default."""
    import dataclasses
    import typing

    from ..sim import SimulationConfig

    hints = typing.get_type_hints(SimulationConfig)
    params = []
    for spec in dataclasses.fields(SimulationConfig):
        name = _SIMULATE_NAMES.get(spec.name)
        if name is None:
            name = spec.name
            for suffix in _UNIT_SUFFIXES:
                if name.endswith(suffix):
                    name = name[: -len(suffix)]
                    break
        unit = spec.metadata.get("unit")
        text = spec.metadata.get("help", "") + (f" [{unit}]" if unit else "")
        text += (
            f" [default: {spec.default}]" if spec.default is not None else " [default: scenario]"
        )
        params.append(_click_option(spec, hints, "--" + name.replace("_", "-"), text))
    return params


@main.command(cls=_LazyOptionsCommand, params_factory=_simulate_params)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="OUT.c3d")
@_handles_errors
def simulate(output, **settings) -> None:
    """Write a synthetic trial OUT.c3d with its ground truth (OUT.truth.csv, OUT.truth.json).

    Scenarios: treadmill-walk, treadmill-run, overground-walk, standing. The same --seed gives
    byte-identical files; unset options take the scenario's defaults.
    """
    from ..sim import SimulationConfig, simulate, write_simulation

    config = SimulationConfig(**{k: v for k, v in settings.items() if v is not None})
    written = write_simulation(simulate(config), output)
    click.echo("comfusion: wrote " + ", ".join(str(p) for p in written), err=True)


def _validate_params() -> list[click.Option]:
    """The scenarios come from the validation harness (imported only when ``validate`` is
    used): the simulator's, the cases built on them and the ``+gaps`` ones."""
    from ..study.validate import SCENARIOS

    return [
        click.Option(
            ["--scenario", "scenarios"],
            multiple=True,
            type=click.Choice(SCENARIOS),
            help="Scenario to simulate (repeat; default: all without +gaps; '+gaps': realistic "
            "marker gaps, 0.2-2 s on head, hand, trunk, thigh and foot markers).",
        )
    ]


@main.command(cls=_LazyOptionsCommand, params_factory=_validate_params)
@click.option("--seeds", type=int, default=3, show_default=True, help="Trials per scenario.")
@click.option("--duration", type=float, default=20.0, show_default=True, help="Trial length, s.")
@click.option(
    "--method",
    "methods",
    multiple=True,
    help="Variants to compare (repeat; default: every method and mode).",
)
@click.option("--jobs", type=int, default=None, help="Worker processes [default: CPU count].")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), help="Also write JSON.")
@click.option("--keep", type=click.Path(file_okay=False), help="Keep the simulated trials here.")
@_handles_errors
def validate(scenarios, seeds, duration, methods, jobs, json_path, keep) -> None:
    """Compare the estimators on simulated trials with ground truth (RMSE, MAME, error bands).

    Every trial goes through the same reader and pipeline as a lab's files. Prints per
    scenario and method the RMSE and MAME per axis in mm (Masuya & Sugihara eq. 31-32), the
    RMSE on wrench-complete frames, the error RMS below f2, between f2 and f1 and above f1, and
    the mid-flight vertical-acceleration error for trials with flight.
    """
    import os
    from pathlib import Path

    from ..study.validate import (
        DEFAULT_SCENARIOS,
        VARIANTS,
        format_validation,
        run_validation,
        scores_as_dict,
    )

    chosen = VARIANTS
    if methods:
        unknown = [m for m in methods if m not in VARIANTS]
        if unknown:
            raise ComfusionError(f"unknown method {unknown[0]!r}; choose from {list(VARIANTS)}")
        chosen = {m: VARIANTS[m] for m in methods}
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
    scores = run_validation(
        scenarios or DEFAULT_SCENARIOS,
        seeds=seeds,
        duration_s=duration,
        variants=chosen,
        workdir=keep,
        jobs=jobs or os.cpu_count() or 1,
    )
    click.echo(format_validation(scores))
    if json_path:
        Path(json_path).write_text(json.dumps(scores_as_dict(scores), indent=2) + "\n")
