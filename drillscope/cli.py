"""The ``drillscope`` command line.

Every command turns bad input (a :class:`~drillscope.errors.DrillscopeError`) into one
sentence on standard error and exit code 2; any other failure is an internal error, exit
code 1 (set ``DRILLSCOPE_DEBUG=1`` for the traceback). Heavy libraries are imported inside
the commands so that ``drillscope --help`` stays fast.
"""

from __future__ import annotations

import json
import math
import os
import sys
from functools import wraps
from pathlib import Path
from typing import Any, Callable, Optional

import typer

from . import __version__
from .errors import DrillscopeError

app = typer.Typer(
    name="drillscope",
    help="What the bit was doing, from surface drilling data.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is plain: "[rad/s]", "drillscope[dask]" shown as written
)


def _fail(message: str, code: int) -> None:
    typer.echo(f"drillscope: error: {_shown(message)}", err=True)
    raise typer.Exit(code)


def _shown(text: object) -> str:
    """Text from a file, or a file name, for the console: unprintable characters (an escape
    sequence or a newline in a name) written as Python escapes, everything else as is."""
    s = str(text)
    return s if s.isprintable() else "".join(
        c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in s)


def _console(stderr: bool = False):  # type: ignore[no-untyped-def]
    """The rich console for tables: no markup (a file named "[/bold]x.csv" prints as it is
    named), and no wrapping at 80 columns when the output is not a terminal."""
    from rich.console import Console

    plain = {"stderr": stderr, "markup": False, "highlight": False, "emoji": False}
    console = Console(**plain)
    return console if console.is_terminal else Console(**plain, width=1 << 16, soft_wrap=True)


def _listed(lines: list[str], noun: str, shown: int = 5) -> list[str]:
    """The first ``shown`` of ``lines``, indented, and how many more there are."""
    from .qc import counted

    more = [f"  and {counted(len(lines) - shown, 'more ' + noun)} (summary.json lists them all)"] if len(lines) > shown else []
    return [f"  {_shown(line)}" for line in lines[:shown]] + more


def _guarded(func: Callable[..., Any]) -> Callable[..., Any]:
    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except DrillscopeError as exc:
            _fail(str(exc), 2)
        except typer.Exit:
            raise
        except Exception as exc:  # internal error: exit 1, traceback on request
            if os.environ.get("DRILLSCOPE_DEBUG"):
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (set DRILLSCOPE_DEBUG=1 for the traceback)", 1)

    return wrapper


def _version(value: bool) -> None:
    if value:
        typer.echo(f"drillscope {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Optional[bool] = typer.Option(None, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """What the bit was doing, from surface drilling data."""


@app.command()
@_guarded
def simulate(
    scenario: Optional[Path] = typer.Argument(None, help="Scenario TOML file (or use --preset)."),
    preset: Optional[str] = typer.Option(None, "--preset", "-p", help="Bundled scenario: pi, lqg, smooth, mild, well."),
    out: Path = typer.Option(..., "--out", "-o", help="Output log file; the suffix picks the format (.csv)."),
    string: Optional[Path] = typer.Option(None, "--string", help="Drill-string parameter TOML; the scenario's [string] table overrides it."),
    duration: Optional[float] = typer.Option(None, help="Override the duration [s]."),
    rate: Optional[float] = typer.Option(None, help="Override the output rate [Hz]."),
    seed: Optional[int] = typer.Option(None, help="Override the noise seed."),
    fmt: Optional[str] = typer.Option(None, "--format", help="Output format plugin name (default: by suffix)."),
    viewer: str = typer.Option("auto", "--viewer", help="rerun sink: auto, save (<out>.rrd beside the log), spawn, connect (with --url), serve, none."),
    url: Optional[str] = typer.Option(None, "--url", help="Viewer address for --viewer connect (auto connects when given)."),
    bind: Optional[str] = typer.Option(None, "--bind", help="IP address --viewer serve listens on (default 127.0.0.1, this machine only; 0.0.0.0 for every interface)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing output file."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print nothing on success."),
) -> None:
    """Simulate a scenario and write the surface log with its ground truth.

    `drillscope simulate sweep SPEC.toml` runs a grid of scenarios instead (the stick-slip
    map; `drillscope simulate sweep --help`).
    """
    from .errors import ScenarioError
    from .formats import writer_for
    from .metrics import crossing_period, swing_index
    from .params import load_string
    from .scenario import load_preset, load_scenario
    from .simulate import simulate as run

    from .viewer import preflight

    if (scenario is None) == (preset is None):
        raise ScenarioError("give either a scenario file or --preset NAME, not both or neither.")
    preflight(viewer, url, bind)
    recording = out.with_suffix(".rrd")
    for target in (out, recording) if viewer in ("auto", "save") else (out,):
        if target.exists() and not force:
            raise ScenarioError(f"{target}: already exists; pass --force to replace it, or choose another --out.")
    if not out.parent.is_dir():
        raise ScenarioError(f"{out}: the folder {out.parent} does not exist; create it or choose another --out.")
    writer = writer_for(out, fmt)
    base = load_string(string)
    sc = load_preset(preset, base) if preset is not None else load_scenario(scenario, base)  # type: ignore[arg-type]
    for name, value in (("duration", duration), ("output_rate", rate)):
        if value is not None and not value > 0:
            raise ScenarioError(f"--{'rate' if name == 'output_rate' else name} = {value:g} must be positive.")
    if seed is not None and seed < 0:
        raise ScenarioError(f"--seed = {seed} must be a whole number >= 0.")
    if duration is not None and sc.schedule is not None:
        raise ScenarioError(f"scenario {sc.name!r} follows a depth schedule, which sets its duration "
                            f"({sc.duration:g} s); leave out --duration or change the [schedule].")
    sc = sc.with_(
        duration=duration or sc.duration, output_rate=rate or sc.output_rate,
        seed=sc.seed if seed is None else seed,
    )
    sim = run(sc)
    log = sim.log()
    writer.write(log, out)
    note = _stream_simulation(sim, viewer, recording, url) if viewer != "serve" else None
    if not quiet:
        if note:
            typer.echo(_shown(note))
        t, wb = log.time, log["truth_bit_speed"]
        late = t >= min(30.0, 0.5 * t[-1])
        typer.echo(f"wrote {_shown(out)} ({writer.name}): {len(log)} samples, {sc.duration:g} s at {sc.output_rate:g} Hz, scenario {sc.name!r}")
        ssi = swing_index(wb[late])
        cycle = crossing_period(t[late], wb[late]) if ssi >= 0.05 else float("nan")
        period = f", period {cycle:.2f} s" if cycle == cycle else ", no full oscillation period"
        typer.echo(
            f"bit speed after {t[late][0]:g} s: {wb[late].min():.2f} to {wb[late].max():.2f} rad/s, "
            f"swing index {ssi:.2f}{period}"
        )
    if viewer == "serve":
        from .viewer import log_simulation

        _serve(lambda rec: log_simulation(rec, sim), out.stem, url, bind)


def _stream_simulation(sim: Any, mode: str, recording: Path, url: Optional[str]) -> str | None:
    """Send a simulation to the rerun sink; a saved recording is written beside it and
    renamed into place when complete. Return the sentence saying where it went."""
    import tempfile

    from .tomlio import shared_mode
    from .viewer import close_stream, log_simulation, open_stream

    if mode == "none":
        return None
    fd, tmp = tempfile.mkstemp(prefix=f".{recording.name}.", dir=recording.parent)
    os.close(fd)
    try:
        rec, note = open_stream(mode, application_id="drillscope", recording_name=recording.stem,
                                save_path=Path(tmp), url=url)
        try:
            log_simulation(rec, sim)
        finally:
            close_stream(rec, mode)
        if Path(tmp).stat().st_size:
            os.chmod(tmp, shared_mode())  # mkstemp makes it private
            os.replace(tmp, recording)
            note = note.replace(tmp, str(recording))
    finally:
        Path(tmp).unlink(missing_ok=True)
    return note


@app.command("simulate-sweep", hidden=True)
@_guarded
def simulate_sweep(
    spec_path: Path = typer.Argument(..., metavar="SPEC.toml", help="Sweep file: base scenario and [sweep] axes (docs/sweep.md)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output folder (default sweep-out/<spec stem>)."),
    string: Optional[Path] = typer.Option(None, "--string", help="Drill-string parameter TOML under the base scenario."),
    detector: Optional[Path] = typer.Option(None, "--detector", help="Detector TOML ([severity] thresholds, stick speed)."),
    duration: Optional[float] = typer.Option(None, help="Override the duration of every run [s]."),
    rate: Optional[float] = typer.Option(None, help="Override the output rate [Hz]."),
    skip: Optional[float] = typer.Option(None, help="Seconds of each run left out of its classification."),
    start: Optional[str] = typer.Option(None, help="Initial state of every run: base, rest or steady."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", help="Worker processes (default: the cores available)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address (or DRILLSCOPE_SCHEDULER); needs drillscope[dask]."),
    as_json: bool = typer.Option(False, "--json", help="Print sweep.json to standard output."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print nothing on success."),
    force: bool = typer.Option(False, "--force", help="Replace an existing output folder."),
) -> None:
    """Simulate a grid of set-points, WOB and string parameters: the stick-slip map."""
    from . import pool
    from .detect import load_detector_settings
    from .errors import ScenarioError
    from .params import load_string
    from .sweep import load_sweep
    from .sweeprun import check_sweep_folder, run_sweep, write_sweep

    for name, value in (("duration", duration), ("rate", rate)):
        if value is not None and not (0 < value < 1e9):
            raise ScenarioError(f"--{name} = {value:g} is impossible; give a positive, finite number.")
    spec = load_sweep(spec_path, load_string(string) if string else None)
    if duration is not None or rate is not None:
        spec = spec.with_(base=spec.base.with_(duration=duration or spec.base.duration,
                                               output_rate=rate or spec.base.output_rate))
    if skip is not None or start is not None:
        spec = spec.with_(**{k: v for k, v in (("skip", skip), ("start", start)) if v is not None})
    target = out or Path("sweep-out") / spec_path.stem
    check_sweep_folder(target, force)  # before the work
    progress = _progress(quiet or as_json, spec.size)
    with progress:
        task = progress.add_task(f"simulating {spec.size} points", total=spec.size)
        result = run_sweep(spec, jobs=jobs, scheduler=pool.scheduler_address(scheduler),
                           settings=load_detector_settings(detector), on_done=lambda o: progress.update(task, advance=1))
    write_sweep(result, target, force=force)
    if as_json:
        typer.echo((target / "sweep.json").read_text(encoding="utf-8"), nl=False)
    elif not quiet:
        counts = ", ".join(f"{k} {v}" for k, v in result.severity_count().items() if v)
        typer.echo(f"{spec.size} points in {result.elapsed_s:.1f} s ({result.workers}): {counts}")
        typer.echo(f"wrote {_shown(target)}/: sweep.csv, sweep.json, map.png")
    errors = result.table.loc[result.table["status"] == "failed", "error"]
    for error in errors.iloc[:3]:
        typer.echo(f"drillscope: error: a sweep point failed: {_shown(error)}", err=True)
    if len(errors) > 3:
        typer.echo(f"drillscope: error: {len(errors) - 3} more points failed (sweep.csv lists them)", err=True)
    if len(errors):
        raise typer.Exit(1 if errors.str.startswith("internal error").any() else 2)


@app.command()
@_guarded
def design(
    string: Optional[Path] = typer.Option(None, "--string", help="Drill-string parameter TOML (default: the paper's)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON for scripts."),
) -> None:
    """Print the reduced model, the LQR gains and the Kalman gains."""
    import numpy as np

    from .design import PAPER_QC, PAPER_QN, PAPER_RC, PAPER_RN
    from .design import design as run_design
    from .params import load_string
    from .reduced import reduced_model

    model = reduced_model(load_string(string))
    d = run_design(model)

    def arr(a: np.ndarray) -> Any:
        a = np.asarray(a)
        if np.iscomplexobj(a):
            return [[float(z.real), float(z.imag)] for z in a]
        return a.tolist()

    doc = {
        "string": str(string) if string else "paper",
        "J1": model.J1, "J2": model.J2, "kT": model.kT, "cT": model.cT,
        "A_m": arr(model.A_m), "B_m": arr(model.B_m), "B_dm": arr(model.B_dm),
        "A0": arr(model.A0), "B0": arr(model.B0), "C0": arr(model.C0), "D0": arr(model.D0),
        "lqr": {"Qc": list(PAPER_QC), "Rc": PAPER_RC, "K": arr(d.K), "poles": arr(d.controller_poles),
                "controllable": d.controllable},
        "kalman": {"Q": PAPER_QN, "R": list(PAPER_RN), "L": arr(d.L), "poles": arr(d.estimator_poles),
                   "observable": d.observable},
    }
    if as_json:
        typer.echo(json.dumps(doc, indent=2))
        return
    np.set_printoptions(precision=5, suppress=False, linewidth=100)
    lines = [
        f"reduced model (eqs 17-26) from {doc['string']} parameters",
        f"  J1 = {model.J1:g} kg·m²   J2 = {model.J2:g} kg·m²   kT = {model.kT:.5g} N·m/rad   cT = {model.cT:.5g} N·m·s/rad",
        f"  A_m =\n{np.array2string(model.A_m, prefix='  ')}",
        f"  B_m = {model.B_m.ravel()}   B_dm = {model.B_dm.ravel()}",
        f"  A0 =\n{np.array2string(model.A0, prefix='  ')}",
        f"  B0 = {model.B0.ravel()}   D0 = {model.D0.ravel()}",
        f"  C0 =\n{np.array2string(model.C0, prefix='  ')}",
        f"LQR (eq 31), Qc = diag{PAPER_QC}, Rc = {PAPER_RC:g}: {'controllable' if d.controllable else 'NOT controllable'}",
        f"  K = {np.array2string(d.K, precision=2)}",
        f"  closed-loop poles = {np.array2string(d.controller_poles, precision=4)} 1/s",
        f"Kalman estimator (eqs 27-28), Q = {PAPER_QN:g}, R = {PAPER_RN[0]:g}·I: {'observable' if d.observable else 'NOT observable'}",
        f"  L =\n{np.array2string(d.L, prefix='  ', precision=5)}",
        f"  estimator poles = {np.array2string(d.estimator_poles, precision=4)} 1/s",
    ]
    typer.echo("\n".join(lines))


def _depths(text: str) -> list[float]:
    """Depths [m] from a comma-separated list such as ``1000,2000,3000``."""
    from .errors import ParameterError

    out = []
    for part in text.split(","):
        try:
            value = float(part)
        except ValueError:
            raise ParameterError(f"--depth {text!r}: {part.strip()!r} is not a number; give depths in metres "
                                 f"separated by commas, e.g. --depth 1000,2000,3000.") from None
        out.append(value)
    return out


@app.command("string")
@_guarded
def string_command(
    path: Path = typer.Argument(..., help="String geometry TOML ([rig], [mud], [bit], [[section]] from the bit up)."),
    depth: str = typer.Option(..., "--depth", help="Bit depths [m], comma-separated, e.g. 1000,2000,3000."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON for scripts."),
) -> None:
    """Print the lumped chain of a string geometry at each bit depth, with its natural periods."""
    from .geometry import load_geometry, reduce
    from .params import string_tables

    geometry = load_geometry(path)
    rows = []
    for d in _depths(depth):
        r = reduce(geometry, d)
        rows.append({"depth_m": r.depth, "string": string_tables(r.string)["string"],
                     "natural_periods_s": [float(x) for x in r.periods],
                     "continuum_periods_s": [float(x) for x in r.continuum_periods],
                     "quarter_wave_s": r.quarter_wave, "inertia_scale": r.inertia_scale})
    if as_json:
        typer.echo(json.dumps({"geometry": str(path), "depths": rows}, indent=2))
        return
    keys = ("Jr", "Jp", "Jc", "Jb", "kp", "kc", "kb", "cr", "cp", "cc", "cb", "cm")
    lines = [f"lumped chain of {path} (top drive held for the periods)"]
    for row in rows:
        s = row["string"]
        lines += [
            f"bit depth {row['depth_m']:g} m",
            "  " + "   ".join(f"{k} = {s[k]:.5g}" for k in keys[:4]) + " kg·m²",
            "  " + "   ".join(f"{k} = {s[k]:.5g}" for k in keys[4:7]) + " N·m/rad",
            "  " + "   ".join(f"{k} = {s[k]:.5g}" for k in keys[7:]) + " N·m·s/rad",
            f"  natural periods {row['natural_periods_s'][0]:.4g} s, {row['natural_periods_s'][1]:.4g} s "
            f"(continuous string {row['continuum_periods_s'][0]:.4g} s, {row['continuum_periods_s'][1]:.4g} s); "
            f"4L/c = {row['quarter_wave_s']:.4g} s",
        ]
    typer.echo("\n".join(lines))


@app.command()
@_guarded
def inspect(
    log_path: Path = typer.Argument(..., metavar="LOG", help="Log file to read."),
    mapping: Optional[list[str]] = typer.Option(None, "--map", help="ROLE=COLUMN[:UNIT], COLUMN a header name or 1-based number; repeatable."),
    channel_map: Optional[Path] = typer.Option(None, "--channel-map", help="Channel-map TOML file ([channels] table)."),
    policy: str = typer.Option("strict", help="strict, or lenient: drop backward time steps, treat bad cells as missing."),
    reader_name: Optional[str] = typer.Option(None, "--reader", help="Reader plugin name (default: by suffix, then sniffing)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON for scripts."),
) -> None:
    """Show what a reader found in a log: channels, units, time base, gaps, warnings."""
    import numpy as np

    from .estimation import RESTART_GAP, _blind_runs
    from .formats import reader_for
    from .qc import GAP_FACTOR, counted, step_stats

    reader = reader_for(log_path, reader_name)
    log = reader.read(log_path, channel_map=_channel_spec(mapping, channel_map), policy=policy)
    depth = log.metadata.get("index") == "depth"
    steps = step_stats(log.time)
    # the runs the estimator leaves unestimated, as analyze does: its "gap" windows
    restart = max(RESTART_GAP, 5.0 * steps["median_step_s"]) if len(log) > 1 else RESTART_GAP
    speed = log["surface_speed"] if "surface_speed" in log else log["surface_angle"] if "surface_angle" in log else None
    blind = [] if speed is None else _blind_runs(log.time, np.isfinite(speed), restart)
    doc = {
        "source": log.source,
        "reader": f"{reader.name} {reader.version}",
        "index": "depth" if depth else "time",
        "metadata": log.metadata,
        "samples": len(log),
        "start_time": log.start_time.isoformat() if log.start_time else None,
        "duration_s": float(log.time[-1] - log.time[0]) if len(log) else 0.0,
        **steps,
        "channels": [
            {"role": role, "unit": ch.unit, "source_name": ch.source_name, "source_unit": ch.source_unit,
             "conversion": ch.conversion, "valid": int(np.isfinite(ch.values).sum())}
            for role, ch in log.channels.items()
        ],
        "gaps": [list(g) for g in log.gaps],
        "unmeasured_runs": [[float(log.time[a]), float(log.time[b - 1])] for a, b in blind],
        "rotating": [list(r) for r in log.rotating],
        "warnings": log.warnings,
        "history": log.history,
    }
    if as_json:
        typer.echo(json.dumps(doc, indent=2))
        return
    if depth:  # a depth-indexed log: Log.time holds the depth [m]
        head = [f"{_shown(log.source)}: read by {doc['reader']}, indexed by depth (no time: analyze needs a time log), "
                f"{counted(doc['samples'], 'sample')} from {log.time[0]:g} m to {log.time[-1]:g} m",
                f"depth step: median {steps['median_step_s']:.6g} m, min {steps['min_step_s']:.6g} m, "
                f"max {steps['max_step_s']:.6g} m"]
    else:
        head = [f"{_shown(log.source)}: read by {doc['reader']}, {counted(doc['samples'], 'sample')} over {doc['duration_s']:g} s"
                + (f" from {doc['start_time']}" if doc["start_time"] else ""),
                f"time step: median {steps['median_step_s']:.6g} s ({steps['sample_rate_hz']:.6g} Hz), "
                f"min {steps['min_step_s']:.6g} s, max {steps['max_step_s']:.6g} s, jitter {steps['jitter_s']:.3g} s (std)"]
    facts = {k: v for k, v in log.metadata.items() if k != "index"}
    lines = [
        *head,
        *([_shown(", ".join(f"{k.replace('_', ' ')}: {v}" for k, v in facts.items()))] if facts else []),
        f"{'role':24s} {'source name':24s} {'source unit':12s} {'SI unit':8s} {'conversion':18s} valid",
    ]
    for ch in doc["channels"]:
        lines.append(f"{ch['role']:24s} {_shown(ch['source_name']):24s} {_shown(ch['source_unit']):12s} {ch['unit']:8s} "
                     f"{ch['conversion']:18s} {ch['valid']}")
    def spans(head: str, found: list[list[float]], shown: int = 20) -> str:
        return (head + "".join(f"\n  {a:g} s to {b:g} s" for a, b in found[:shown])
                + (f"\n  ... {len(found) - shown} more" if len(found) > shown else ""))

    unmeasured = sum(b - a for a, b in blind)
    lines.append(spans(f"gaps in time (steps over {GAP_FACTOR:g} median steps): {len(log.gaps)}", doc["gaps"]))
    lines.append(spans(f"runs without a speed measurement over {restart:g} s (analyze's gap windows): {len(blind)}"
                       + (f", {counted(unmeasured, 'sample')} ({unmeasured / len(log):.0%} of the log)" if blind else ""),
                       doc["unmeasured_runs"]))
    lines.append(spans(f"rotating segments: {len(log.rotating)}", doc["rotating"]))
    lines.append(f"warnings: {len(log.warnings)}" + "".join(f"\n  {_shown(w)}" for w in log.warnings))
    typer.echo("\n".join(lines))


def _channel_spec(mapping: Optional[list[str]], channel_map: Optional[Path]) -> dict[str, Any] | None:
    from .mnemonics import load_channel_map, parse_map_option

    spec = load_channel_map(channel_map) if channel_map else {}
    spec.update(parse_map_option(mapping or []))
    return spec or None


def _expand(paths: list[Path]) -> tuple[list[Path], bool]:
    """Expand glob patterns the shell left alone (quoted, or for a Dask cluster); return
    the paths and whether a pattern was given."""
    import glob

    from .errors import FormatError

    out: list[Path] = []
    pattern = False
    for p in paths:
        if glob.has_magic(str(p)) and not p.exists():
            pattern = True
            found = sorted(glob.glob(str(p), recursive=True))
            if not found:
                raise FormatError(f"{p}: no file matches this pattern; check the path.")
            out.extend(Path(f) for f in found)
        else:
            out.append(p)
    return out, pattern


def _summary_table(doc: dict[str, Any], out: Path) -> None:
    from rich.table import Table

    def num(x: Any, fmt: str = ".3g", unit: str = "") -> str:
        return "—" if x is None else f"{x:{fmt}}{unit}"

    def word(x: Any) -> str:
        return "—" if x is None else str(x)

    from .qc import counted

    o = doc["overall"]
    console = _console()
    for sentence in [o.get("withheld"), *(f"{n}." for n in doc["detector"].get("notes", []))]:
        if sentence:  # what the log cannot show comes first
            console.print(_shown(sentence))
    console.print(f"{_shown(doc['source']['path'])}: {counted(doc['samples'], 'sample')}, {doc['duration_s']:.6g} s")
    table = Table()
    table.add_column("overall")
    table.add_column("value", justify="right")
    surface = o.get("surface_indices") or {}
    if o.get("withheld"):
        table.add_row("model fit", f"inconsistent (NIS {num(doc['model_fit']['nis'], '.3g')})")
        table.add_row("torque index (surface)", num(surface.get("torque_index"), ".2f"))
        table.add_row("speed index (surface)", num(surface.get("rpm_index"), ".2f"))
    table.add_row("severity (median window)", word(o["severity"]))
    table.add_row("worst window", word(o["worst"]))
    table.add_row("SSI", num(o["ssi"], ".2f"))
    table.add_row("stick-slip period", num(o["period_s"], ".2f", " s"))
    table.add_row("period from surface torque", num(doc["torque_period_s"], ".2f", " s"))
    table.add_row("first natural period", num(doc["natural_period_s"], ".2f", " s"))
    table.add_row("stick fraction", num(o["stick_fraction"], ".0%"))
    table.add_row("windows", f"{counted(len(doc['windows']), 'window')} of {num(doc['detector']['window_s'], '.4g', ' s')}")
    shares = ", ".join(f"{k} {v:.0%}" for k, v in doc["severity_fraction"].items() if v > 0)
    table.add_row("time share", shares)
    table.add_row("events", str(len(doc["events"])))
    if "by_state" in doc:
        b, rig = doc["by_state"], doc["rig_state"]
        table.add_row(f"severity in {'+'.join(b['states'])}", f"{word(b['severity'])} (SSI {num(b['ssi'], '.2f')}, "
                      f"worst {word(b['worst'])})")
        table.add_row("rig states", ", ".join(f"{k} {v:.0%}" for k, v in rig["time_fraction"].items() if v >= 0.005))
        table.add_row("stands, connections", f"{len(doc['stands'])}, {len(rig['connections'])}")
        if rig.get("activity") and rig["activity"]["agreement"] is not None:
            table.add_row("agreement with rig_activity", f"{rig['activity']['agreement']:.1%} of "
                          f"{rig['activity']['labelled']} labelled samples")
    table.add_row("warnings", str(len(doc["warnings"])))
    console.print(table)
    events = [f"event {e['t_start']:.6g} s to {e['t_end']:.6g} s: worst {e['worst']}, period {num(e['period_s'], '.2f', ' s')}"
              for e in doc["events"]]
    for line in _listed(events, "event", 10) + (["warnings:"] if doc["warnings"] else []) + _listed(doc["warnings"], "warning"):
        console.print(line)
    console.print(f"wrote {_shown(out)}/: {', '.join(sorted(_shown(p.name) for p in out.iterdir() if not p.name.startswith('.')))}")


@app.command()
@_guarded
def analyze(
    logs: list[Path] = typer.Argument(..., metavar="LOG...", help="Log files or glob patterns to analyze."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output folder (default drillscope-out/<log stem>; with several logs, their parent)."),
    mapping: Optional[list[str]] = typer.Option(None, "--map", help="ROLE=COLUMN[:UNIT], COLUMN a header name or 1-based number; repeatable."),
    channel_map: Optional[Path] = typer.Option(None, "--channel-map", help="Channel-map TOML file ([channels] table)."),
    policy: str = typer.Option("strict", help="strict, or lenient: drop backward time steps, treat bad cells as missing."),
    reader: Optional[str] = typer.Option(None, "--reader", help="Reader plugin name (default: by suffix, then sniffing)."),
    string: Optional[Path] = typer.Option(None, "--string", help="Drill-string TOML, lumped or a geometry (default: the paper's)."),
    depth: Optional[float] = typer.Option(None, "--depth", help="Bit depth [m] for a geometry --string on a log without a depth channel (wins over the channel)."),
    model: str = typer.Option("chain", "--model", help="Estimator model: chain (default) or reduced (the paper's)."),
    causal: bool = typer.Option(False, "--causal", help="Report the causal filter's estimates instead of the smoother's."),
    speed_noise: Optional[float] = typer.Option(None, "--speed-noise", help="Surface-speed noise std [rad/s] (default: measured on the log)."),
    torque_noise: Optional[float] = typer.Option(None, "--torque-noise", help="Surface-torque noise std [N·m] (default: measured on the log)."),
    detector: Optional[Path] = typer.Option(None, "--detector", help="Detector TOML ([severity] thresholds, [detector] options)."),
    window: Optional[float] = typer.Option(None, "--window", help="Window length [s] (default: three stick-slip periods)."),
    start_depth: Optional[float] = typer.Option(None, "--start-depth", help="Bit depth [m] at the first sample, for depth tracked from the block (default 0: depths from there)."),
    states: str = typer.Option("drilling,sliding", "--states", help="Rig states the stick-slip statistics cover, comma-separated (default drilling,sliding)."),
    depth_step: float = typer.Option(10.0, "--depth-step", help="Depth interval of the per-depth results [m]."),
    table_format: str = typer.Option("parquet", "--table-format", help="Estimates table file: parquet (default), csv, or a format plugin that writes tables (las)."),
    old_table_format: Optional[str] = typer.Option(None, "--format", hidden=True),  # the old spelling of --table-format
    report: bool = typer.Option(True, "--report/--no-report", help="Write report.html into each output folder."),
    viewer: str = typer.Option("auto", "--viewer", help="rerun sink: auto, save (<out>/<stem>.rrd), spawn, connect (with --url), serve, none."),
    url: Optional[str] = typer.Option(None, "--url", help="Viewer address for --viewer connect (auto connects when given)."),
    bind: Optional[str] = typer.Option(None, "--bind", help="IP address --viewer serve listens on (default 127.0.0.1, this machine only; 0.0.0.0 for every interface)."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", help="Worker processes for several logs (default: the cores available)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address (or DRILLSCOPE_SCHEDULER); needs drillscope[dask]."),
    chunk: Optional[str] = typer.Option(None, "--chunk", help="Chunk length [s] for a long log analysed in bounded memory, or off (default: 3600 s chunks for files over 512 MB)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary JSON to standard output."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print nothing on success."),
    force: bool = typer.Option(False, "--force", help="Replace existing output folders."),
) -> None:
    """Estimate bit speed and friction from surface data, classify stick-slip, write the results.

    Several logs run on a local process pool (or a Dask cluster with --scheduler); a log
    that fails is reported and the others finish, and fleet.json sums them up.
    """
    from dataclasses import replace

    from . import pool
    from .analysis import check_output_folder, table_formats
    from .detect import load_detector_settings
    from .errors import FormatError, ParameterError
    from .fleet import AnalyzeJob, AnalyzeOptions, ReadOptions, analyze_file, fleet_summary, run_token
    from .noise import Noise
    from .rigstate import STATES, load_rig_state_settings
    from .geometry import Geometry, load_string_or_geometry
    from .fleet import write_fleet
    from .viewer import preflight

    table_format = old_table_format or table_format
    if table_format not in table_formats():
        raise ParameterError(f"--table-format {table_format!r} is unknown; use one of {', '.join(table_formats())}.")
    for name, value in (("--speed-noise", speed_noise), ("--torque-noise", torque_noise), ("--window", window)):
        if value is not None and not (0 < value < 1e12):
            raise ParameterError(f"{name} = {value:g} is impossible; give a positive, finite number.")
    chunk_s = _chunk_length(chunk)
    logs, pattern = _expand(logs)
    fleet_run = pattern or len(logs) > 1  # one folder per log under --out, and fleet.json
    from .outputs import folder_name

    stems = [p.stem if out is not None and not fleet_run else folder_name(p.stem, str(p)) for p in logs]
    if len(set(stems)) < len(stems):
        raise FormatError(f"two logs share the name {next(s for s in stems if stems.count(s) > 1)!r}; analyze them "
                          "in separate runs with --out.")
    if len(logs) > 1 and viewer in ("spawn", "serve"):
        raise ParameterError(f"--viewer {viewer} takes one log; with {len(logs)} logs use --viewer save, connect or none.")
    if len(logs) > 1 and viewer == "auto":  # resolved once: workers must not race to open viewers
        viewer = "connect" if url else "save"
    preflight(viewer, url, bind)
    base = (out or Path("drillscope-out")) if fleet_run else None
    # absolute: workers (a Dask cluster's too) resolve paths against their own working folder
    targets = [(out or Path("drillscope-out") / stem if base is None else base / stem).absolute() for stem in stems]
    for target in targets:  # checked before any work
        check_output_folder(target, force)
    fleet_path = base / "fleet.json" if base is not None else None
    if fleet_path is not None and (fleet_path.is_dir() or (fleet_path.exists() and not force)):
        raise FormatError(f"{fleet_path}: already exists; pass --force to replace it, or choose another --out.")
    settings = load_detector_settings(detector)
    if window is not None:
        settings = replace(settings, window_s=window)
    chosen = tuple(x.strip() for x in states.split(",") if x.strip())
    unknown = [x for x in chosen if x not in STATES]
    if unknown or not chosen:
        raise ParameterError(f"--states {states!r}: {unknown[0] + ' is not a rig state' if unknown else 'names none'}; "
                             f"give some of {', '.join(STATES)}, comma-separated.")
    if not (0 < depth_step < 1e6):
        raise ParameterError(f"--depth-step = {depth_step:g} is impossible; give a positive number of metres.")
    if start_depth is not None and not (-1e5 < start_depth < 1e5):
        raise ParameterError(f"--start-depth = {start_depth:g} is impossible; give the bit depth in metres.")
    drill_string = load_string_or_geometry(string)
    if depth is not None:
        if not isinstance(drill_string, Geometry):
            raise ParameterError(f"--depth {depth:g} applies to a string geometry; give one with --string, or leave "
                                 "out --depth for a lumped string.")
        drill_string.lengths(depth)  # checked before any work
    options = AnalyzeOptions(
        string=drill_string, string_source=str(string) if string else "paper", depth=depth, model=model,
        smoother=not causal, noise=Noise(speed_noise or 0.0, torque_noise or 0.0, 0.0), detector=settings,
        table_format=table_format, force=force, report=report, viewer=viewer, url=url, chunk=chunk_s,
        rig_state=load_rig_state_settings(detector), start_depth=start_depth, states=chosen, depth_step=depth_step)
    read = ReadOptions(_channel_spec(mapping, channel_map), policy, reader)
    token = run_token()  # a job Dask runs again finds the folder it finished by this (drillscope.fleet)
    batch = [AnalyzeJob(path.absolute(), target, read, options, str(path), token)
             for path, target in zip(logs, targets)]
    address = pool.scheduler_address(scheduler)
    progress = _progress(quiet or as_json, len(batch))
    with progress:
        task = progress.add_task(f"analyzing {len(batch)} log{'s' if len(batch) > 1 else ''}", total=len(batch))
        outcomes = pool.run(analyze_file, batch, jobs=jobs, scheduler=address, preload=("drillscope.fleet",),
                            on_done=lambda o: progress.update(task, advance=1))
    docs = [(o.value["summary"], job.out) for o, job in zip(outcomes, batch) if o.ok]  # type: ignore[index]
    fleet = fleet_summary(batch, outcomes)
    if fleet_path is not None:
        write_fleet(fleet, fleet_path)
    if as_json:
        payload = fleet if fleet_path is not None else docs[0][0] if docs else None
        if payload is not None:
            typer.echo(json.dumps(payload, indent=1, ensure_ascii=False))
    elif not quiet:
        for (doc, target), o in zip(docs, (o for o in outcomes if o.ok)):
            _summary_table(doc, target)
            for note in o.value["notes"]:  # type: ignore[index]
                typer.echo(_shown(note))
        if fleet_path is not None:
            _fleet_table(fleet, fleet_path)
    failed = [(job, o) for job, o in zip(batch, outcomes) if not o.ok]
    for job, o in failed:
        typer.echo(f"drillscope: error: {o.error}", err=True)
    if failed:
        raise typer.Exit(1 if any(o.internal for _, o in failed) else 2)
    if viewer == "serve" and "analysis" in outcomes[0].value:  # type: ignore[operator]  # one whole log, analysed here
        from .viewer import log_analysis

        value = outcomes[0].value
        _serve(lambda rec: log_analysis(rec, value["analysis"], value["summary"]), logs[0].stem,  # type: ignore[index]
               url, bind)


def _chunk_length(value: Optional[str]) -> Optional[float]:
    """``--chunk``: None (by file size), 0 (off) or a length [s]."""
    from .errors import ParameterError

    if value is None or value == "auto":
        return None
    if value == "off":
        return 0.0
    try:
        seconds = float(value)
    except ValueError:
        seconds = math.nan
    if not 120 <= seconds < 1e9:
        raise ParameterError(f"--chunk {value!r} is impossible; give a length of at least 120 s, auto or off.")
    return seconds


def _serve(send: Callable[[Any], None], name: str, url: Optional[str], bind: Optional[str]) -> None:
    """Serve a recording over gRPC on ``bind`` (default loopback) until interrupted (Ctrl-C)."""
    from .viewer import close_stream, keep_serving, open_stream

    rec, sentence = open_stream("serve", application_id="drillscope", recording_name=name, save_path=None, url=url,
                                bind=bind)
    try:
        send(rec)
        typer.echo(f"{sentence} (Ctrl-C stops serving)")
        keep_serving(rec)
    except KeyboardInterrupt:
        pass
    finally:
        close_stream(rec, "serve")


def _fleet_table(fleet: dict[str, Any], path: Path) -> None:
    from rich.table import Table

    from .qc import counted

    console = _console()
    console.print(f"{counted(fleet['logs_total'], 'log')}, {fleet['logs_failed']} failed")
    table = Table()
    table.add_column("log", no_wrap=True, min_width=max((len(_shown(Path(e["path"]).name)) for e in fleet["logs"]), default=3))
    for name in ("severity", "worst", "period", "time share (moderate and worse)", "events"):
        table.add_column(name)
    for e in fleet["logs"]:
        if not e["ok"]:
            table.add_row(_shown(Path(e["path"]).name), "failed", "—", "—", "—", "—")
            continue
        share = sum(v for k, v in e["severity_fraction"].items() if k in ("moderate", "severe", "critical"))
        period = "—" if e["period_s"] is None else f"{e['period_s']:.2f} s"
        table.add_row(_shown(Path(e["path"]).name), str(e["severity"]), str(e["worst"]), period, f"{share:.0%}", str(e["events"]))
    console.print(table)
    console.print(f"wrote {_shown(path)}")


@app.command()
@_guarded
def validate(
    scenarios: Optional[list[Path]] = typer.Argument(None, metavar="[SCENARIO.toml...]", help="Scenario files (default: the bundled presets)."),
    out: Path = typer.Option(Path("validation.json"), "--out", "-o", help="Where to write the results."),
    skip: float = typer.Option(30.0, "--skip", help="Seconds of each simulation left out (the wind-up from rest)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing output file."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print nothing; the exit code tells."),
    truth: Optional[str] = typer.Option(None, "--truth", help="Validate logs (the arguments) against their measured bit speed, the channel of this role (e.g. downhole_speed)."),
    mapping: Optional[list[str]] = typer.Option(None, "--map", help="With --truth: ROLE=COLUMN[:UNIT]; repeatable."),
    channel_map: Optional[Path] = typer.Option(None, "--channel-map", help="With --truth: channel-map TOML file."),
    string: Optional[Path] = typer.Option(None, "--string", help="With --truth: drill-string TOML (default: the paper's)."),
) -> None:
    """Simulate, analyze and compare with the ground truth (or, with --truth, analyze logs and
    compare with their measured bit speed); exit 1 when a figure misses its tolerance."""
    from .errors import ParameterError
    from .scenario import load_preset, load_scenario, preset_names
    from .validation import validate_log, validate_scenario

    if truth is not None:
        from .fleet import ReadOptions, read_log
        from .params import load_string

        if not scenarios:
            raise ParameterError("validate --truth needs the logs to validate; give their paths.")
        if out.exists() and not force:
            raise ParameterError(f"{out}: already exists; pass --force to replace it, or choose another --out.")
        read = ReadOptions(_channel_spec(mapping, channel_map))
        base = load_string(string) if string else None
        results = [validate_log(read_log(p, read), truth, base, string_source=str(string) if string else "paper")
                   for p in scenarios]
        _validation_output(results, out, "log", f"validation against the measured {truth}; written to {out}", quiet)
        return
    if out.exists() and not force:
        raise ParameterError(f"{out}: already exists; pass --force to replace it, or choose another --out.")
    if out.is_dir() or not out.parent.is_dir():
        raise ParameterError(f"{out}: {'is a folder' if out.is_dir() else f'the folder {out.parent} does not exist'}; "
                             "give a file in an existing folder with --out.")
    if not skip >= 0:
        raise ParameterError(f"--skip = {skip:g} is impossible; give a number of seconds >= 0.")
    chosen = [load_scenario(p) for p in scenarios] if scenarios else [load_preset(n) for n in preset_names()]
    for sc in chosen:
        if sc.duration <= skip + 10.0:
            raise ParameterError(f"scenario {sc.name!r} lasts {sc.duration:g} s, too short to score after --skip {skip:g} s; "
                                 "make it longer or lower --skip.")
    results = [validate_scenario(sc, skip_s=skip) for sc in chosen]
    _validation_output(results, out, "scenario", f"validation against ground truth (from {skip:g} s); written to {out}",
                       quiet)


def _validation_output(results: list[dict[str, Any]], out: Path, name: str, title: str, quiet: bool) -> None:
    """Write the validation document, print its table (unless ``quiet``), exit 1 on a miss."""
    from .errors import ParameterError
    from .tomlio import atomic_write_bytes

    if out.is_dir() or not out.parent.is_dir():
        raise ParameterError(f"{out}: {'is a folder' if out.is_dir() else f'the folder {out.parent} does not exist'}; "
                             "give a file in an existing folder with --out.")
    doc = {"schema": "drillscope.validation/1", "drillscope_version": __version__, "tolerances": results[0]["tolerances"],
           "ok": all(r["ok"] for r in results), f"{name}s": [{k: v for k, v in r.items() if k != "tolerances"} for r in results]}
    atomic_write_bytes(out, (json.dumps(doc, indent=1) + "\n").encode())
    if not quiet:
        from rich.table import Table

        def f(x: Any, fmt: str) -> str:
            return "—" if x is None else format(x, fmt)

        console = _console()
        console.print(_shown(title))
        table = Table()
        for col in (name, "Hz", "filter RMS", "smoother RMS", "±2σ coverage", "SSI rel err", "SSI abs err", "period err",
                    "class agreement", "severity", ""):
            table.add_column(col, justify="left" if col in (name, "severity") else "right")
        for r in results:
            table.add_row(str(r[name]), f(r["rate_hz"], "g"), f(r["filter_rms"], ".2f"),
                          f"{r['smoother_rms']:.2f} ≤ {r['smoother_rms_limit']:.2f}", f(r["coverage"], ".0%"),
                          f(r["ssi_error"], ".1%"), f(r["ssi_abs_error"], ".3f"), f(r["period_error"], ".2%"),
                          f"{f(r['class_agreement'], '.0%')} of {r['eligible_windows']}", str(r["overall_severity"]),
                          "ok" if r["ok"] else "MISSED: " + ", ".join(k for k, v in r["passed"].items() if not v))
        console.print(table)
    if not doc["ok"]:
        raise typer.Exit(1)


def _progress(hidden: bool, count: int):  # type: ignore[no-untyped-def]
    """A rich progress bar on standard error (hidden for --quiet, --json and non-terminals)."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    return Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=console,
                    disable=hidden or not console.is_terminal, transient=True)


@app.command()
@_guarded
def report(
    folders: list[Path] = typer.Argument(..., metavar="DIR...", help="Analysis folders (or folders of them, e.g. drillscope-out)."),
    out: Path = typer.Option(Path("report.html"), "--out", "-o", help="The report file to write."),
    title: Optional[str] = typer.Option(None, "--title", help="Report title (default: from the logs)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing report."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print nothing on success."),
) -> None:
    """Combine analysis folders (all logs of one well, say) into one report, ordered by start time."""
    from .errors import FormatError
    from .report import load_result, render_report, write_report

    if out.exists() and not force:
        raise FormatError(f"{out}: already exists; pass --force to replace it, or choose another --out.")
    found: list[Path] = []
    skipped: list[Path] = []
    for folder in folders:
        if folder.is_dir() and not (folder / "summary.json").exists():
            inner = sorted(p.parent for p in folder.glob("*/summary.json"))
            if inner:  # a folder of analysis folders (drillscope-out): the others are named below
                found.extend(inner)
                skipped.extend(p for p in sorted(folder.iterdir()) if p.is_dir() and p not in inner
                               and not p.name.startswith("."))
                continue
        found.append(folder)
    unique = list({f.resolve(): f for f in found}.values())  # a folder given twice is one log
    results = [load_result(folder) for folder in unique]
    write_report(render_report(results, title=title), out)
    if not quiet:
        typer.echo(f"wrote {_shown(out)}: {len(results)} log{'s' if len(results) != 1 else ''}")
        for folder in skipped:
            typer.echo(f"left out {_shown(folder)}: no summary.json in it (not an analysis folder)")


@app.command("plugins")
@_guarded
def list_plugins() -> None:
    """List the installed log-format plugins with their versions."""
    from .formats import plugins as installed

    for plugin in installed().values():
        can = "read, write" if callable(getattr(plugin, "write", None)) else "read"
        typer.echo(f"{plugin.name:10s} {plugin.version:10s} {', '.join(plugin.suffixes):12s} {can}  ({type(plugin).__module__})")


@app.command()
@_guarded
def presets() -> None:
    """List the bundled simulation presets."""
    from .scenario import load_preset, preset_names

    for name in preset_names():
        typer.echo(f"{name:8s} {load_preset(name).description}")


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point; returns the exit code (tests call it with ``argv``).

    Unless the user set it, numpy's transparent-huge-page advice is turned off for the
    process (``NUMPY_MADVISE_HUGEPAGE=0``, read when numpy is first imported): a command
    touches its large arrays once, and where the kernel defragments on madvise (the
    common ``defrag=madvise`` setting) the first touch of huge pages stalls on compaction.
    Measured in docs/performance.md.
    """
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    if argv is None:  # the command line, not a test: a kill unwinds like Ctrl-C (temporary files removed)
        import signal

        signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        if args[:2] == ["simulate", "sweep"]:  # a sub-command of simulate, which also takes a file
            sweep = typer.main.get_command(app).commands["simulate-sweep"]  # type: ignore[attr-defined]
            sweep.main(args=args[2:], prog_name="drillscope simulate sweep")
        else:
            app(args=args, prog_name="drillscope")
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
