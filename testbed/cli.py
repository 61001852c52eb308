"""The ``testbed`` command line (typer). Bad input: one-line error, exit code 2, no output.

Every layer raises :class:`testbed.errors.TestbedError` (or a subclass) for input it
refuses; :class:`_OneLineErrors` turns it, a bad flag (typer's usage errors) and a
controller spec the registry refuses into ``error: <one line>`` on stderr and exit code 2,
in this one place, for every command. Commands validate their flags and output paths
before they create anything, so a refused command writes nothing.
"""

from __future__ import annotations

import errno
import json
import os
import sys
import tempfile
from enum import Enum
from pathlib import Path
from typing import Optional

import typer
from typer.core import TyperGroup

from testbed.errors import TestbedError, one_line

BAD_INPUT = 2          # exit code of refused input
INTERRUPTED = 130      # exit code after SIGINT / SIGTERM
_BAD_PATH_ERRNOS = {errno.EACCES, errno.EPERM, errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EEXIST,
                    errno.EROFS, errno.ENAMETOOLONG}


def _error_line(exc: BaseException) -> tuple[str, int] | None:
    """(one-line message, exit code) for the exceptions the CLI reports without a traceback;
    None for anything else (a bug: its traceback is shown)."""
    from typer._click.exceptions import ClickException, NoArgsIsHelpError, UsageError

    # an exception class can only have been raised if its module was imported: no import here
    spec_error = getattr(sys.modules.get("controllers.registry"), "ControllerSpecError", TestbedError)
    render_error = getattr(sys.modules.get("testbed.viz.render"), "RenderError", TestbedError)

    if isinstance(exc, NoArgsIsHelpError):
        return None
    if isinstance(exc, UsageError):
        where = f"{exc.ctx.command_path}: " if exc.ctx is not None else ""
        return f"{where}{exc.format_message()}", BAD_INPUT
    if isinstance(exc, ClickException):
        return exc.format_message(), exc.exit_code
    if isinstance(exc, (TestbedError, spec_error)):
        return str(exc), BAD_INPUT
    if isinstance(exc, render_error):           # no working GL: not bad input, but no traceback either
        return str(exc), 1
    if isinstance(exc, OSError) and exc.filename is not None:
        return (f"{exc.filename}: {exc.strerror or exc}",
                BAD_INPUT if exc.errno in _BAD_PATH_ERRNOS else 1)
    return None


class _OneLineErrors(TyperGroup):
    """The one place where refused input becomes ``error: <one line>`` and exit code 2 (see
    the module docstring); also used by typer's CliRunner, which calls ``main`` too."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        from typer._click.exceptions import NoArgsIsHelpError

        try:
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                              standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) else 0
        except NoArgsIsHelpError as exc:
            typer.echo(exc.ctx.get_help())
            code = BAD_INPUT
        except typer.Abort:
            typer.echo("aborted", err=True)
            code = 1
        except Exception as exc:
            line = _error_line(exc)
            if line is None:
                raise
            typer.echo(f"error: {one_line(line[0])}", err=True)
            code = line[1]
        if standalone_mode:
            sys.exit(code)
        return code


app = typer.Typer(cls=_OneLineErrors, add_completion=True, no_args_is_help=True,
                  help="Roboat formation-control testbed: MuJoCo plant, controllers, scenarios.")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks (ratios measured side by side).")
app.add_typer(bench_app, name="bench")


# ---------------------------------------------------------------- fixed choices
# Options with fixed choices are enums (``--help`` lists them; typer rejects others with
# exit 2 and the allowed values); options mixing fixed words and a pattern are checked by a
# callback that raises typer.BadParameter (also exit 2) naming what is allowed.

class PlantChoice(str, Enum):
    nominal = "nominal"
    field = "field"


class ExcitationKind(str, Enum):
    multisine = "multisine"
    prbs = "prbs"
    steps = "steps"


class ExportFormat(str, Enum):
    csv = "csv"
    parquet = "parquet"
    mat = "mat"


FIELD_EFFECT_CHOICES = ("current", "wind", "thrusters")
TEST_MATRIX = ("S1", "S2", "S3", "S4", "S5", "S6", "E2", "E3", "E4", "E5", "E6")   # reproduce --only
IDENTIFY_OPTION_CHOICES = ("quadratic", "thrust-gain")


def _comma_choices(allowed: tuple[str, ...]):
    def check(value: Optional[str]) -> Optional[str]:
        if value is None:
            return None
        items = [v.strip() for v in value.split(",") if v.strip()]
        bad = [v for v in items if v not in allowed]
        if bad:
            raise typer.BadParameter(f"unknown {', '.join(repr(b) for b in bad)}; allowed (comma-separated): "
                                     f"{', '.join(allowed)}")
        return value
    return check


def _complete_words(words: tuple[str, ...]):
    def complete(incomplete: str):
        return [w for w in words if w.startswith(incomplete)]
    return complete


def _check_camera(value: str) -> str:
    if value in ("overview", "top") or (value.startswith("chase:") and value[len("chase:"):].strip()):
        return value
    raise typer.BadParameter(f"{value!r}: allowed overview, top or chase:VESSEL (a vessel of the run, "
                             "e.g. chase:leader)")


def _check_scheduler(value: Optional[str]) -> Optional[str]:
    if value is None or not value.strip() or value == "local":
        return value
    for scheme in ("tcp://", "tls://"):
        rest = value[len(scheme):] if value.startswith(scheme) else None
        if rest and ":" in rest and rest.rsplit(":", 1)[1].isdigit() and rest.rsplit(":", 1)[0]:
            return value
    raise typer.BadParameter(f"{value!r}: allowed local or a Dask scheduler address tcp://HOST:PORT "
                             "(or tls://HOST:PORT)")


def _complete_scenarios(incomplete: str):
    try:
        from testbed.scenario.schema import registry

        return [n for n in registry() if n.startswith(incomplete)]
    except Exception:  # noqa: BLE001 - completion must never fail loudly
        return []


def _version_callback(value: bool) -> None:
    if value:
        from testbed.machine import software_info

        info = software_info()
        commit = info["git_commit"] + (" (uncommitted changes)" if info.get("git_dirty") else "")
        typer.echo(f"roboat-testbed {info['version']}")
        typer.echo(f"git commit: {commit} ({info['git_source']})")
        typer.echo(f"python {info['python']}")
        for name, ver in info["libraries"].items():
            typer.echo(f"{name} {ver}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version_callback, is_eager=True,
                                       help="Print the package version, git commit and key library versions, "
                                            "and exit.")) -> None:
    """Roboat formation-control testbed: MuJoCo plant, controllers, scenarios."""


def _fail(msg: str, code: int = 2) -> None:
    """Refuse (exit 2, through the one error handler) or stop with another exit code."""
    if code == BAD_INPUT:
        raise TestbedError(msg)
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def _at_least(flag: str, value, lo: int) -> None:
    """Refuse an integer option below ``lo`` (None: not given)."""
    if value is not None and value < lo:
        raise TestbedError(f"{flag} {value}: must be >= {lo}")


def _out_dir(path: Path, flag: str = "--out") -> Path:
    """Refuse an output folder that cannot be one (an existing file, below a file, not
    writable) before anything is created."""
    if path.exists() and not path.is_dir():
        raise TestbedError(f"{flag} {path}: exists and is not a folder")
    anc = path
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise TestbedError(f"{flag} {path}: {anc} is not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise TestbedError(f"{flag} {path}: {anc} is not writable")
    return path


def _out_file(path: Path, flag: str = "--out", suffixes: tuple[str, ...] = ()) -> Path:
    """Refuse an output file name that cannot be one (a folder, below a file, not writable,
    a suffix other than ``suffixes``) before anything is created."""
    if path.is_dir() or not path.name:
        raise TestbedError(f"{flag} {path}: is a folder; expected a file name")
    if suffixes and path.suffix.lower() not in suffixes:
        raise TestbedError(f"{flag} {path}: expected a file name ending in {' or '.join(suffixes)}")
    _out_dir(path.parent, flag)
    return path


def _in_file(path: Path, what: str) -> Path:
    if not path.is_file():
        raise TestbedError(f"{path}: {'is a folder, not a file' if path.is_dir() else 'no such file'}; "
                           f"expected {what}")
    return path


def _sweep_log_lines() -> None:
    """The sweep engine's progress lines on stderr (logger ``testbed``), not other libraries' logs."""
    import logging

    lg = logging.getLogger("testbed")
    if not lg.handlers:
        h = logging.StreamHandler()
        h.setFormatter(logging.Formatter("%(message)s"))
        lg.addHandler(h)
        lg.setLevel(logging.INFO)
        lg.propagate = False                 # once, even where a library gave the root logger a handler


def _write_json_atomic(obj: dict, path: Path) -> None:
    _write_text_atomic(json.dumps(obj, indent=2), path)


def _write_text_atomic(text: str, path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    except OSError as exc:                   # name the file asked for, not the temporary one
        raise OSError(exc.errno, f"cannot write: {exc.strerror}", str(path)) from None
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@app.command()
def replay(
    thrust: Path = typer.Option(..., "--thrust", help="CSV with header t,u1,u2,u3,u4 (s, N)."),
    duration: float = typer.Option(..., "--duration", help="Length of the replay, s."),
    dt: float = typer.Option(0.1, "--dt", help="Output interval, s."),
    plant: PlantChoice = typer.Option(PlantChoice.nominal, "--plant", help="Plant fidelity."),
    seed: int = typer.Option(0, "--seed", help="Seed of the field plant's disturbances."),
    initial: str = typer.Option("0,0,0,0,0,0", "--initial", help="x,y,psi,u,v,r (NED, SI)."),
    out: Path = typer.Option(..., "--out", help="Output CSV t,x,y,psi,u,v,r (or an MCAP run log if it ends in .mcap)."),
    physics_dt: Optional[float] = typer.Option(None, "--physics-dt", help="Physics step, s (default: plant default)."),
    field_effects: Optional[str] = typer.Option(None, "--field-effects", callback=_comma_choices(FIELD_EFFECT_CHOICES),
                                                autocompletion=_complete_words(FIELD_EFFECT_CHOICES),
                                                help="With --plant field: the preset's effects to switch on, a comma-separated subset of current,wind,thrusters (default all)."),
    with_thrust: bool = typer.Option(False, "--with-thrust", help="CSV output: add columns u1..u4 (the input of testbed identify)."),
) -> None:
    """Open-loop replay of a thrust sequence on the plant."""
    from testbed.sim.replay import (InputError, read_thrust_csv, replay as run_replay, write_state_csv,
                                write_state_mcap)

    plant = plant.value
    try:
        init = [float(v) for v in initial.split(",")]
    except ValueError:
        raise InputError(f"--initial {initial!r}: expected 6 numbers x,y,psi,u,v,r") from None
    if len(init) != 6:
        raise InputError(f"--initial {initial!r}: expected 6 numbers x,y,psi,u,v,r")
    if physics_dt is not None and not 0 < physics_dt < float("inf"):
        raise InputError(f"--physics-dt {physics_dt}: must be a finite number > 0 s")
    if seed < 0:
        raise InputError(f"--seed {seed}: must be >= 0")
    _out_file(out)
    effects = None
    if field_effects is not None:
        effects = tuple(e.strip() for e in field_effects.split(",") if e.strip())
    times, u = read_thrust_csv(thrust)
    rows, u_out = run_replay(times, u, duration, dt, plant, init, timestep=physics_dt, seed=seed,
                             effects=effects, return_thrust=True)
    if out.suffix.lower() == ".mcap":
        write_state_mcap(rows, u_out, out, {"thrust_file": str(thrust), "plant": plant, "seed": seed,
                                            "field_effects": field_effects or ("all" if plant == "field" else "")})
    else:
        write_state_csv(rows, out, u_out if with_thrust else None)
    typer.echo(f"wrote {out} ({len(rows)} rows)")


@app.command()
def excite(
    out: Path = typer.Option(..., "--out", help="Output thrust CSV t,u1,u2,u3,u4 (the input of testbed replay --thrust)."),
    duration: float = typer.Option(300.0, "--duration", help="Length, s."),
    kind: ExcitationKind = typer.Option(ExcitationKind.multisine, "--kind", help="Excitation signal (steps: piecewise-constant, per thruster)."),
    seed: int = typer.Option(0, "--seed", help="Seed (phases of the multisine, shifts of the PRBS)."),
    amplitude: Optional[float] = typer.Option(None, "--amplitude", help="Largest thruster peak as a fraction of the thrust limit (default 0.3 multisine, 0.2 prbs, 0.5 steps)."),
    dt: float = typer.Option(0.1, "--dt", help="Row interval, s (use the replay's --dt)."),
    band: str = typer.Option("0.01,0.5", "--band", help="Multisine band f_min,f_max, Hz."),
    clock: float = typer.Option(1.0, "--clock", help="PRBS bit time / steps hold time, s."),
    model: str = typer.Option("roboat", "--model", help="Vessel model folder (thrust limits, geometry)."),
) -> None:
    """Excitation for identification runs: multisine, PRBS or steps per thruster, seeded, within the thrust limits."""
    from testbed.identify.excitation import ExcitationError, excitation, write_thrust_csv

    kind = kind.value
    try:
        f_min, f_max = (float(x) for x in band.split(","))
    except ValueError:
        raise ExcitationError(f"--band {band!r}: expected f_min,f_max in Hz") from None
    if seed < 0:
        raise ExcitationError(f"--seed {seed}: must be >= 0")
    _out_file(out)
    times, u = excitation(kind, duration, seed, dt, amplitude, model, f_min=f_min, f_max=f_max, clock=clock)
    write_thrust_csv(times, u, out)
    typer.echo(f"wrote {out} ({len(times)} rows, {kind}, seed {seed}, peak {abs(u).max():.2f} N)")


@app.command()
def identify(
    log: Path = typer.Argument(..., help="MCAP from testbed run/replay, or CSV t,x,y,psi,u1,u2,u3,u4[,u,v,r]."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default <log dir>/identify_<log name>)."),
    vessel: Optional[str] = typer.Option(None, "--vessel", help="MCAP with several vessels: which one (default the first)."),
    options: Optional[str] = typer.Option(None, "--options", callback=_comma_choices(IDENTIFY_OPTION_CHOICES),
                                          autocompletion=_complete_words(IDENTIFY_OPTION_CHOICES),
                                          help="Extra parameters, comma-separated: quadratic, thrust-gain."),
    output_error: bool = typer.Option(True, "--output-error/--least-squares", help="Refine the least squares by output error (simulation; the default), whose estimate and interval are then the reported ones; --least-squares: the equation-error LS alone (faster, biased on noisy logs and logs that turn fast)."),
    bootstrap: int = typer.Option(200, "--bootstrap", help="Moving-block bootstrap resamples of the LS interval (0: none)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the bootstrap."),
    window: Optional[float] = typer.Option(None, "--window", help="Differentiator window, s (default: chosen from the log's noise)."),
    segment: float = typer.Option(10.0, "--segment", help="Output-error segment length, s."),
) -> None:
    """Fit the 3-DOF design model to a log: params.json, estimate.json and report.md."""
    from testbed.identify.fit import DiffSettings, IdentifyError, identify as run_identify, load_log, parse_options
    from testbed.identify.report import write_outputs

    opts = parse_options(options)
    if bootstrap < 0:
        raise IdentifyError(f"--bootstrap {bootstrap}: must be >= 0")
    if seed < 0:
        raise IdentifyError(f"--seed {seed}: must be >= 0")
    if window is not None and not 0 < window < float("inf"):
        raise IdentifyError(f"--window {window}: must be a finite number > 0 s")
    if not 0 < segment < float("inf"):
        raise IdentifyError(f"--segment {segment}: must be a finite number > 0 s")
    out_dir = _out_dir(out or log.parent / f"identify_{log.stem}")
    data = load_log(log, vessel, opts)
    res = run_identify(data, opts, output_error, bootstrap, seed,
                       None if window is None else DiffSettings(window), segment)
    if data.note:
        typer.echo(f"{log}: {data.note}")
    if res.settings.get("warning"):
        typer.echo(f"warning: {res.settings['warning']}")
    fin = res.final
    for i, n in enumerate(fin.names):
        typer.echo(f"  {n:>4} = {fin.theta[i]:10.5g}  [{fin.lo[i]:.5g}, {fin.hi[i]:.5g}]")
    v = res.validation["reinitialised"]
    typer.echo(f"held back: RMSE position {v['rmse_position_m']:.3g} m, heading {v['rmse_psi_rad']:.3g} rad "
               f"(re-initialised every {v['every_s']:g} s); estimator {fin.method}")
    write_outputs(res, out_dir)
    typer.echo(f"wrote {out_dir}")


@app.command("identify-study")
def identify_study(
    out: Path = typer.Option(Path("out/identify_study"), "--out", help="Output folder (report.md, study.json, fits, S3 runs)."),
    seeds: int = typer.Option(20, "--seeds", help="Noise seeds of the coverage check."),
    excitation_seed: int = typer.Option(0, "--excitation-seed", help="Excitation (and field disturbance) seed of the nominal and field runs."),
    duration: float = typer.Option(300.0, "--duration", help="Excitation length, s."),
    workers: int = typer.Option(2, "--workers", help="Worker processes for the seeds and the S3 runs."),
    bootstrap: int = typer.Option(200, "--bootstrap", help="LS bootstrap resamples."),
    no_s3: bool = typer.Option(False, "--no-s3", help="Skip the S3 runs."),
    s3_duration: Optional[float] = typer.Option(None, "--s3-duration", help="Override S3's duration, s (default: the scenario's)."),
) -> None:
    """Identification study: nominal recovery, noisy coverage, field bias per effect, S3 KPI change."""
    from testbed.identify.study import run_study

    if seeds < 1 or workers < 1 or not 0 < duration < float("inf") or bootstrap < 0 or excitation_seed < 0:
        raise TestbedError(f"--seeds {seeds}, --workers {workers}, --duration {duration}, --bootstrap {bootstrap}, "
                           f"--excitation-seed {excitation_seed}: --seeds and --workers must be >= 1, --duration a "
                           "finite number > 0 s, --bootstrap and --excitation-seed >= 0")
    if s3_duration is not None and not 0 < s3_duration < float("inf"):
        raise TestbedError(f"--s3-duration {s3_duration}: must be a finite number > 0 s")
    _out_dir(out)
    from testbed.progress import Progress

    with Progress("identify-study", unit="fit") as prog:
        report = run_study(out, seeds, excitation_seed, duration, workers, bootstrap, not no_s3, s3_duration,
                           echo=prog.write, progress=prog.step)
    typer.echo(f"wrote {report}")


@bench_app.command("plant")
def bench_plant(json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here."),
                steps: int = typer.Option(2000, help="Steps per round."),
                rounds: int = typer.Option(7, help="Interleaved rounds.")) -> None:
    """Steps/s of the plant with hydrodynamics vs the same MJCF bare, 1, 3 and 10 vessels."""
    from testbed.bench import plant as bp

    if steps < 1 or rounds < 1:
        raise TestbedError(f"--steps {steps}, --rounds {rounds}: must be >= 1")
    if json_file:
        _out_file(json_file, "--json")
    res = bp.run(steps=steps, rounds=rounds)
    for n, r in res["vessels"].items():
        typer.echo(f"{n:>3} vessel(s): bare {r['bare_steps_per_s']:9.0f} steps/s   "
                   f"plant {r['plant_steps_per_s']:9.0f} steps/s   ratio {r['ratio']:.3f}")
    res["field"] = bp.run_field(rounds=max(3, rounds // 2))
    for n, r in res["field"].items():
        typer.echo(f"{n:>3} vessel(s), runner loop: nominal {r['nominal_steps_per_s']:9.0f} steps/s   "
                   f"field preset {r['field_steps_per_s']:9.0f} steps/s   cost {r['cost_ratio']:.2f}x")
    typer.echo(f"machine: {res['machine'].get('cpu', res['machine']['processor'])}, "
               f"{res['machine']['cpus']} cpus")
    if json_file:
        _write_json_atomic(res, json_file)


@bench_app.command("loop")
def bench_loop(json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here."),
               duration: float = typer.Option(60.0, "--duration", help="Simulated seconds per case."),
               cases: str = typer.Option("S3,S2,E3,formation10", "--cases",
                                         help="Comma-separated: registry scenarios and formationN (N vessels)."),
               repeats: int = typer.Option(3, "--repeats", help="Loop and replay pairs per case, in turn; "
                                                               "the least of each is taken (>= 1)."),
               agent_threads: int = typer.Option(1, "--agent-threads", help="Threads stepping the agents of a "
                                                 "control instant concurrently (1-64; the same run).")) -> None:
    """The closed loop against the physics it drives: loop / physics-only wall time, RTF, each part's share."""
    from testbed.bench import loop as bl

    if not 0 < duration < float("inf"):
        _fail(f"--duration {duration}: must be a finite number > 0 s")
    if not 1 <= repeats <= 100:
        _fail(f"--repeats {repeats}: must be an integer in 1..100")
    if not 1 <= agent_threads <= 64:
        _fail(f"--agent-threads {agent_threads}: must be an integer in 1..64")
    if json_file:
        _out_file(json_file, "--json")
    names = tuple(c.strip() for c in cases.split(",") if c.strip())
    if not names:
        _fail(f"--cases {cases!r}: expected comma-separated scenarios or formationN, e.g. S3,formation10")
    res = bl.run(duration, names, repeats, agent_threads)   # an unknown scenario: ScenarioError, one line
    for name, r in res["cases"].items():
        sh = "  ".join(f"{p} {100 * r['shares'][p]:.0f}%" for p in bl.PARTS)
        typer.echo(f"{name:>12} ({r['vessels']} vessels): loop/physics {r['loop_over_physics']:.2f} "
                   f"(median of {r['repeats']} pairs {r['loop_over_physics_median']:.2f})  "
                   f"rtf {r['rtf']:.1f}x (physics only {r['physics_rtf']:.1f}x)  {sh}")
    typer.echo(f"machine: {res['machine'].get('cpu', res['machine']['processor'])}, {res['machine']['cpus']} cpus")
    if json_file:
        _write_json_atomic(res, json_file)


@bench_app.command("controllers")
def bench_controllers(json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here.")) -> None:
    """Median and p99 solve times of NMPC, FL-MPC + allocation, MILP and PI on the design model."""
    from controllers import bench

    if json_file:
        _out_file(json_file, "--json")
    res = bench.run()
    for k in ("nmpc", "flmpc", "milp", "pi"):
        if k in res:
            typer.echo(f"{k:>6}: median {res[k]['median_ms']:8.3f} ms   p99 {res[k]['p99_ms']:8.3f} ms"
                       + (f"   failed {res[k]['failed']}" if "failed" in res[k] else ""))
    for solver, r in res.get("nmpc_solvers", {}).items():
        if r.get("median_ms") is not None:
            typer.echo(f"  nmpc with {solver}: median {r['median_ms']:8.3f} ms   p99 {r['p99_ms']:8.3f} ms"
                       f"   failed {r['failed']}")
    for row in res.get("milp_scaling", []):
        typer.echo(f"  milp points={row['points']:>3} horizon={row['horizon']:>3}: "
                   f"median {row['median_ms']:8.2f} ms  p99 {row['p99_ms']:8.2f} ms")
    if json_file:
        _write_json_atomic(res, json_file)


def _load_scenario(scenario: str, seed: Optional[int], overrides: list[str]):
    from testbed.scenario.schema import load

    ov = list(overrides or [])
    if seed is not None:
        ov.append(f"seed={seed}")
    return load(scenario, ov)


@app.command("list")
def list_scenarios() -> None:
    """The scenario registry: name, file and description."""
    from testbed.scenario.schema import ScenarioError, load, registry

    for name, path in registry().items():
        try:
            sc, _ = load(str(path))
            desc = sc.description
        except ScenarioError as exc:
            desc = f"INVALID: {exc}"
        typer.echo(f"{name:<8} {desc}")


@app.command()
def schema(out: Optional[Path] = typer.Option(None, "--out", help="Write the JSON Schema here.")) -> None:
    """The scenario JSON Schema (for editors)."""
    from testbed.scenario.schema import schema_text

    text = schema_text()
    if out:
        _out_file(out)
        _write_text_atomic(text, out)
    else:
        typer.echo(text)


@app.command()
def run(scenario: str = typer.Argument(..., help="Registry name (testbed list) or a YAML path.",
                                       autocompletion=_complete_scenarios),
        out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default runs/<name>)."),
        seed: Optional[int] = typer.Option(None, "--seed", help="Override the scenario seed."),
        set_: list[str] = typer.Option([], "--set", help="dotted.key=value override (repeatable)."),
        video: bool = typer.Option(False, "--video", help="Render video.mp4 at the end."),
        tuned: bool = typer.Option(False, "--tuned", help="Every vessel sails its controller's tuned settings "
                                   "(scenarios/tuned/<controller>.yaml, written by testbed tune)."),
        live: bool = typer.Option(False, "--live", help="Stream the run to the Foxglove app over a WebSocket "
                                                       "server (same topics as run.mcap, which is still written)."),
        host: str = typer.Option("127.0.0.1", "--host", help="With --live: interface to listen on (default "
                                                             "loopback only; 0.0.0.0 exposes the run to the network)."),
        port: int = typer.Option(8765, "--port", min=0, max=65535, help="With --live: TCP port (0: any free port)."),
        pace: Optional[float] = typer.Option(None, "--pace", min=0.0, help="With --live: simulated seconds per "
                                                                          "wall-clock second (default 1; 0: as fast as possible)."),
        agent_threads: int = typer.Option(1, "--agent-threads", help="Threads stepping the agents of a control "
                                          "instant concurrently (1-64): the same run, faster with many vessels "
                                          "(their MILP solves overlap); solve times then include waits.")) -> None:
    """Run a scenario: run.mcap, layout.json (Foxglove), kpis.json and plots in the output folder."""
    from testbed.sim.runner import run_scenario

    if not live and (pace is not None or host != "127.0.0.1" or port != 8765):
        _fail("--pace, --host and --port apply only with --live")
    if not 1 <= agent_threads <= 64:
        _fail(f"--agent-threads {agent_threads}: must be an integer in 1..64")
    if out is not None:
        _out_dir(out)
    if tuned:
        from testbed.studies.tune import tuned_overrides

        extra, missing = tuned_overrides(scenario, list(set_) + ([f"seed={seed}"] if seed is not None else []))
        if missing:
            typer.echo(f"--tuned: no tuned settings for {', '.join(missing)} (testbed tune ...): hand-set")
        set_ = extra + list(set_)      # the user's --set wins over the tuned settings
    sc, text = _load_scenario(scenario, seed, set_)
    if agent_threads > 1 and sc.plant.compute_in_the_loop:
        _fail("--agent-threads > 1 with plant.compute_in_the_loop: the thrust delay is each agent's measured "
              "solve time, which other agents' threads would lengthen; use --agent-threads 1")
    out_dir = _out_dir(out or Path("runs") / sc.name)
    observers, server = [], None
    if live:
        from testbed.logs.live import LiveObserver, LiveServer, LiveServerError

        if not sc.outputs.mcap:
            _fail("--live streams the run log: outputs.mcap must be true")
        try:
            server = LiveServer(host, port)
        except LiveServerError as exc:
            _fail(f"{exc} (another run may hold the port: give --port)")
        server.advertise([v.name for v in sc.vessels])
        observers.append(LiveObserver(server, 1.0 if pace is None else pace))
        typer.echo(f"live: {server.url} (Foxglove: Open connection > Foxglove WebSocket; layout: "
                   f"{out_dir / 'layout.json'})")
        link = server.app_url()
        if link:
            typer.echo(f"live: or open {link}")
    try:
        res = run_scenario(sc, text, out_dir, progress=True, observers=observers, agent_threads=agent_threads)
    finally:
        if server is not None:
            server.close()
    k = res.kpis
    typer.echo(f"{sc.name}: status {res.status}, sim {k['sim_time_s']:.1f} s in {k['wall_time_s']:.1f} s "
               f"(x{k['real_time_factor']:.1f} real time); min separation {k['min_separation']:.2f} m; "
               f"contacts vessel {k['vessel_contacts']} wall {k['wall_contacts']} obstacle {k['obstacle_contacts']}")
    if video:
        from testbed.viz.render import render_run

        render_run(out_dir / "run.mcap", out_dir / "video.mp4")     # RenderError: one line, exit 1
    typer.echo(f"wrote {out_dir}")
    raise typer.Exit(res.exit_code)


@app.command()
def rerun(mcap: Path = typer.Argument(..., help="A run.mcap written by testbed run."),
          out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default: <mcap dir>/rerun)."),
          trust_code: bool = typer.Option(False, "--trust-code", help="Import and run the outside controller code "
                                          "(module:Class or file.py:Class) the stored scenario names.")) -> None:
    """Rerun a logged run exactly, from the scenario YAML and seed stored in its metadata.

    A stored scenario naming outside code (``package.module:Class`` or a controller file) is
    refused unless ``--trust-code`` is given: rerunning would import and run that code."""
    from pydantic import ValidationError

    from testbed.logs.log_reader import LogError, read_run
    from testbed.sim.runner import run_scenario
    from testbed.scenario.schema import (Scenario, ScenarioError, check_semantics, describe_validation_error,
                                         outside_code)
    from testbed.errors import yaml_problem
    import yaml

    _in_file(mcap, "a run.mcap written by testbed run")
    if out is not None:
        _out_dir(out)
    rec = read_run(mcap)                       # LogError: empty, not MCAP, undecodable
    if not rec.complete:
        raise LogError(f"{mcap}: not a complete run log ({rec.error}); only a finished testbed run can be rerun")
    text = rec.metadata.get("scenario_yaml")
    if not text:
        raise LogError(f"{mcap}: metadata 'run' has no scenario_yaml (not a log written by testbed run)")
    try:                              # schema only: check_semantics would import controller code
        sc = Scenario.model_validate(yaml.safe_load(text))
    except ValidationError as exc:
        raise LogError(f"{mcap}: stored scenario invalid: {describe_validation_error(exc)}") from None
    except yaml.YAMLError as exc:
        raise LogError(f"{mcap}: stored scenario invalid: {yaml_problem(exc)}") from None
    specs = outside_code(sc)
    if specs and not trust_code:
        raise TestbedError(f"{mcap}: the stored scenario names outside controller code: {', '.join(specs)}; "
                           "rerunning imports and runs it: give --trust-code to run it (only for logs you trust)")
    try:
        check_semantics(sc, str(mcap))
    except ScenarioError as exc:
        raise LogError(f"{mcap}: stored scenario invalid: {exc}") from None
    out_dir = _out_dir(out or mcap.parent / "rerun")
    res = run_scenario(sc, text, out_dir, progress=True)
    typer.echo(f"reran {sc.name} seed {sc.seed} into {out_dir}: status {res.status}")
    raise typer.Exit(res.exit_code)


@app.command("check-controller")
def check_controller_cmd(
        spec: str = typer.Argument(..., help="Controller spec: pi, nmpc, flmpc, an installed plug-in, "
                                             "package.module:ClassName or path/to/file.py:ClassName."),
        settings: Optional[str] = typer.Option(None, "--settings", help="Controller settings: a JSON object, "
                                               "or the path of a .json file holding one."),
        json_file: Optional[Path] = typer.Option(None, "--json", help="Write the report here (JSON).")) -> None:
    """Conformance battery of a controller on the design model: constructor contract, thrust
    limits, reset, non-finite input, forced failure, tracking a line and a circle; solve times.
    Exit 0 if every check passes, 1 naming the failing checks, 2 for a bad spec or settings."""
    from controllers import conformance
    from controllers.registry import ControllerSpecError
    from testbed.errors import read_text

    st = None
    if json_file:
        _out_file(json_file, "--json")
    if settings is not None:
        src, text = "--settings", settings
        if not settings.lstrip().startswith(("{", "[")) and (Path(settings).exists()
                                                            or settings.lower().endswith(".json")):
            src = settings
            text = read_text(Path(settings), TestbedError, "a JSON object of controller settings")
        try:
            st = json.loads(text)
        except json.JSONDecodeError as exc:
            raise TestbedError(f"{src}: not valid JSON: {exc}") from None
        if not isinstance(st, dict):
            raise TestbedError(f"{src}: expected a JSON object of settings, got {type(st).__name__}")
    from controllers.fossen import FossenParams
    from testbed.resources import vessel_dir

    params = FossenParams.from_yaml(vessel_dir("roboat") / "params.yaml")
    try:
        report = conformance.check_controller(spec, st, params)
    except ControllerSpecError:
        raise                                   # one line, exit 2 (_OneLineErrors)
    except (ValueError, TypeError) as exc:      # the settings the controller's Settings refuse
        raise TestbedError(f"--settings: {exc}") from None
    typer.echo(report.table())
    if json_file:
        _write_json_atomic(report.to_dict(), json_file)
    if not report.passed:
        typer.echo(f"error: {spec}: failed check(s): {', '.join(report.failed_checks)}", err=True)
        raise typer.Exit(1)


@app.command()
def reproduce(out: Path = typer.Option(Path("out/reproduce"), "--out", help="Output folder."),
              only: Optional[str] = typer.Option(None, "--only", callback=_comma_choices(TEST_MATRIX),
                                                 autocompletion=_complete_words(TEST_MATRIX),
                                                 help="Comma-separated subset of S1-S6, E2-E6, e.g. S1,S2."),
              duration: Optional[float] = typer.Option(None, "--duration", help="Override every test's duration, s."),
              video: bool = typer.Option(False, "--video", help="Also render a video per test (640x360, 8x)."),
              seeds: Optional[int] = typer.Option(None, "--seeds", help="Replicates per test and variant (default 5; --quick 2)."),
              quick: bool = typer.Option(False, "--quick", help="A first look: 2 replicates instead of 5."),
              workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes (default: CPU count)."),
              tuned_dir: Optional[Path] = typer.Option(None, "--tuned-dir", help="Tuned settings (default scenarios/tuned).")) -> None:
    """Run S1-S6 and E2-E6 over replicates, hand-set and tuned (resumable), and write report.md:
    the paper's four figures with intervals, robust statistics, per-claim verdicts, trade-off figure."""
    from testbed.reports.reproduce import reproduce as run_all

    n = seeds if seeds is not None else (2 if quick else 5)
    if n < 1:
        _fail(f"--seeds {n}: must be >= 1")
    _at_least("--workers", workers, 1)
    tests = None
    if only is not None:
        tests = [t.strip() for t in only.split(",") if t.strip()]
        if not tests:
            raise TestbedError(f"--only {only!r}: expected comma-separated test names, e.g. S1,S2")
    if duration is not None and not 0 < duration < float("inf"):
        raise TestbedError(f"--duration {duration}: must be a finite number > 0 s")
    if tuned_dir is not None and not tuned_dir.is_dir():
        raise TestbedError(f"--tuned-dir {tuned_dir}: no such folder")
    _out_dir(out)
    _sweep_log_lines()
    cmd = "testbed reproduce" + ("" if len(sys.argv) <= 2 else " " + " ".join(sys.argv[2:]))
    report = run_all(out, tests, duration, video, seeds=n, workers=workers, tuned_dir=tuned_dir, command=cmd)
    typer.echo(f"wrote {report}")


@app.command()
def render(mcap: Path = typer.Argument(..., help="A run.mcap written by testbed run."),
           out: Path = typer.Option(Path("video.mp4"), "--out", help="Output MP4 (H.264)."),
           camera: str = typer.Option("overview", "--camera", callback=_check_camera,
                                      autocompletion=_complete_words(("overview", "top", "chase:")),
                                      help="overview | top | chase:VESSEL"),
           size: str = typer.Option("1280x720", "--size", help="WIDTHxHEIGHT in pixels"),
           fps: int = typer.Option(30, "--fps", help="Frames per second of the video"),
           speed: float = typer.Option(4.0, "--speed", help="Simulated seconds per video second")) -> None:
    """Render a logged run offscreen (MuJoCo, EGL or OSMesa) from its states, without physics."""
    from testbed.viz.render import render_run

    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise TestbedError(f"--size {size!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if w <= 0 or h <= 0 or w % 2 or h % 2 or w > 8192 or h > 8192:
        raise TestbedError(f"--size {size!r}: width and height must be even numbers in 2..8192 (yuv420p)")
    if fps <= 0 or fps > 240:
        raise TestbedError(f"--fps {fps}: must be in 1..240")
    if not 0 < speed < float("inf"):
        raise TestbedError(f"--speed {speed}: must be a finite number > 0")
    _out_file(out, suffixes=(".mp4",))
    _in_file(mcap, "a run.mcap written by testbed run")
    from testbed.progress import Progress

    with Progress("render", unit="frame", min_fraction=0.1) as prog:       # RenderError: exit 1
        info = render_run(mcap, out, camera=camera, size=(w, h), fps=fps, speed=speed,
                          progress=lambda k, n: prog.step(k, n))
    typer.echo(f"wrote {out} ({info.get('frames', '?')} frames)")


@bench_app.command("render")
def bench_render(mcap: Optional[Path] = typer.Argument(None, help="Run to render (default: a short S1 run)."),
                 json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here.")) -> None:
    """Rendering frames/s at 640x480 and 1280x720 (render only, and render + encode)."""
    from testbed.viz.render import bench_render as br, load_view

    if json_file:
        _out_file(json_file, "--json")
    if mcap is not None:
        load_view(_in_file(mcap, "a run.mcap written by testbed run"))    # refuse a bad log before measuring
    res = br(mcap)
    typer.echo(json.dumps(res, indent=2, default=str))
    if json_file:
        _write_json_atomic(res, json_file)


@bench_app.command("live")
def bench_live(scenario: str = typer.Option("S1", "--scenario", help="Scenario to run."),
               duration: float = typer.Option(120.0, "--duration", help="Simulated seconds per run."),
               rounds: int = typer.Option(5, "--rounds", min=1, help="Interleaved rounds (one run of each mode)."),
               json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here.")) -> None:
    """Real-time factor of a run with --live --pace 0 and no client against the plain run."""
    from testbed.bench import live as bl

    if not 0 < duration < float("inf"):
        _fail(f"--duration {duration}: must be a finite number > 0 s")
    if json_file:
        _out_file(json_file, "--json")
    res = bl.run(scenario, duration, rounds)
    for mode in ("plain", "live"):
        typer.echo(f"{mode:>5}: real-time factor median {res['median'][mode]:7.2f}  "
                   f"({', '.join(f'{x:.2f}' for x in res['real_time_factor'][mode])})")
    typer.echo(f"live / plain: {res['live_over_plain']:.3f} (median of the rounds' ratios "
               f"{res['paired_ratio_median']:.3f}); on CPU time: {res['cpu_live_over_plain']:.3f} "
               f"(medians {res['cpu_median']['plain']:.2f} / {res['cpu_median']['live']:.2f}); "
               f"KPIs identical: {res['kpis_identical']}")
    typer.echo(f"machine: {res['machine'].get('cpu', res['machine']['processor'])}, {res['machine']['cpus']} cpus")
    if json_file:
        _write_json_atomic(res, json_file)


@app.command()
def regress(update: bool = typer.Option(False, "--update", help="Rewrite the baselines in scenarios/regression/baselines/ and print the diff against the old ones."),
            only: Optional[str] = typer.Option(None, "--only", help="Comma-separated entries of the set, e.g. S1,fault_solver."),
            out: Path = typer.Option(Path("out/regress"), "--out", help="Runs and summary.md go here."),
            artifacts: Optional[Path] = typer.Option(None, "--artifacts", help="Keep run.mcap and a video of each failing scenario here.")) -> None:
    """Run the regression set (scenarios/regression/set.yaml) and compare with the committed baselines."""
    from testbed.progress import Progress
    from testbed.regression.regress import regress as run_regress

    _out_dir(out)
    if artifacts is not None:
        _out_dir(artifacts, "--artifacts")
    with Progress("regress", unit="run") as prog:
        report = run_regress(update=update, only=only, out_dir=out, artifacts_dir=artifacts, echo=prog.write,
                             progress=prog.step)
    raise typer.Exit(report.exit_code)


@app.command("sweep")
def sweep_cmd(study: Path = typer.Argument(..., help="Study YAML (scenarios/studies/)."),
              out: Path = typer.Option(..., "--out", help="Output folder (records.sqlite, records.parquet, report.md)."),
              workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes (default: CPU count)."),
              scheduler: Optional[str] = typer.Option(None, "--scheduler", callback=_check_scheduler,
                                                      autocompletion=_complete_words(("local", "tcp://")),
                                                      help="Dask: local | tcp://HOST:PORT (default: a process pool)."),
              max_runs: Optional[int] = typer.Option(None, "--max-runs", help="Start at most N runs now."),
              no_report: bool = typer.Option(False, "--no-report", help="Skip report.md."),
              retry_crashed: bool = typer.Option(False, "--retry-crashed", help="Rerun the runs recorded as "
                                                 "'crashed' (their worker died); by default a resume skips them."),
              retry_errors: bool = typer.Option(False, "--retry-errors", help="Rerun the runs recorded as "
                                                "'error' (they raised).")) -> None:
    """Model-mismatch sweep: plan, run in parallel (resumable), export Parquet, write report.md.

    Ctrl-C or SIGTERM abandons the runs in flight (a resume reruns them) and stops every
    worker; a second Ctrl-C kills them at once. A run whose worker dies is recorded as
    'crashed' with the signal or exit code and the command that reproduces it."""
    import logging

    from testbed.studies.sweep import sweep

    _at_least("--workers", workers, 1)
    _at_least("--max-runs", max_runs, 0)
    if scheduler is not None and scheduler.strip() and scheduler != "local" and "://" not in scheduler:
        raise TestbedError(f"--scheduler {scheduler!r}: expected 'local' or a scheduler address tcp://host:port")
    _out_dir(out)
    _sweep_log_lines()
    res = sweep(study, out, workers=workers, scheduler=scheduler, progress=True, max_runs=max_runs,
                retry_errors=retry_errors, retry_crashed=retry_crashed)
    if not no_report and res.records:
        from testbed.studies.report import report

        typer.echo(f"wrote {report(out)}")
    typer.echo(f"{res.ran} ran, {res.skipped} skipped, {res.remaining} remaining, {res.failed} failing, "
               f"{res.crashed} crashed ({res.runs_per_minute:.1f} runs/min)"
               + (f"; interrupted ({res.interrupted}): {res.abandoned} run(s) in flight abandoned, a resume "
                  "reruns them" if res.interrupted else ""))
    raise typer.Exit(INTERRUPTED if res.interrupted else 0 if res.complete else 1)


@app.command("export")
def export_cmd(mcap: Path = typer.Argument(..., help="A run.mcap written by testbed run."),
               fmt: ExportFormat = typer.Option(..., "--format", help="csv / parquet: a file per table (pandas); "
                                                                     "mat: one .mat file (MATLAB, scipy.io.savemat)."),
               out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default <mcap dir>/export).")) -> None:
    """Tables of a run log for pandas and MATLAB: per vessel the state, thrust commanded and
    produced, the reference, tracking errors and solver times and status (and the EKF estimate
    with sensors on); the events and the KPIs."""
    from testbed.logs.export import export_run

    if not mcap.is_file():
        _fail(f"{mcap}: {'not a file' if mcap.exists() else 'no such file'}")
    out_dir = _out_dir(out or mcap.parent / "export")
    files = export_run(mcap, fmt.value, out_dir)          # ExportError (a TestbedError): one line, exit 2
    typer.echo(f"wrote {len(files)} file(s) to {out_dir}: {', '.join(f.name for f in files)}")


@app.command("layout")
def layout_cmd(source: str = typer.Argument("S1", help="A run.mcap, or a scenario (registry name or YAML "
                                                      "path) whose topics the layout shows.",
                                            autocompletion=_complete_scenarios),
               out: Path = typer.Option(Path("layout.json"), "--out", help="Output layout file (JSON)."),
               set_: list[str] = typer.Option([], "--set", help="With a scenario: dotted.key=value override "
                                                                "(repeatable).")) -> None:
    """The Foxglove layout of a run (import it in the app: Layouts > Import from file...): 3D
    scene in frame world, per-vessel plots, solver times, events, KPIs. Every testbed run
    also writes it beside its run.mcap."""
    if source.endswith(".mcap"):
        from testbed.logs.layout import layout_for_topics
        from testbed.logs.log_reader import read_run

        p = Path(source)
        if not p.is_file():
            _fail(f"{source}: no such file")
        _out_file(out)
        rec = read_run(p)                  # TestbedError naming the file: empty, binary, truncated
        if not rec.states:
            _fail(f"{source}: no vessel states (/<vessel>/state): not a testbed run log")
        try:
            bounds = json.loads(rec.metadata["map_bounds_ned"])
        except (KeyError, ValueError):
            bounds = None
        data = layout_for_topics(rec.schema_names, bounds)
    else:
        from testbed.logs.observer import McapObserver
        from testbed.sim.simulation import Simulation

        _out_file(out)
        sc, text = _load_scenario(source, None, set_)
        with tempfile.TemporaryDirectory() as tmp:     # one control period shows every topic
            ob = McapObserver(Path(tmp) / "run.mcap", layout=False)
            sim = Simulation(sc, text, observers=[ob])
            try:
                sim.reset()
                sim.step()
                data = ob.layout_data()
            finally:
                ob.close()
    _write_json_atomic(data, out)
    typer.echo(f"wrote {out} ({len(data['configById'])} panels)")


@app.command("tune")
def tune_cmd(controller: str = typer.Argument(..., help="Controller to tune: pi, nmpc or flmpc (the spec's controllers)."),
             budget: Optional[int] = typer.Option(None, "--budget", help="Runs for this controller (default: the spec's, 120); the same for every controller."),
             out: Path = typer.Option(Path("out/tune"), "--out", help="Output root: sweep/ (records, shared by every controller), <controller>/ (rounds, tune.json, report.md)."),
             spec: Optional[Path] = typer.Option(None, "--spec", help="Tuning spec (default scenarios/tuning/tune.yaml)."),
             workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes (default: CPU count)."),
             scheduler: Optional[str] = typer.Option(None, "--scheduler", callback=_check_scheduler,
                                                     help="Dask: local | tcp://HOST:PORT (default: a process pool)."),
             seeds: Optional[str] = typer.Option(None, "--seeds", help="Comma-separated seeds per scenario (default: each scenario's own)."),
             duration: Optional[float] = typer.Option(None, "--duration", help="Override every tuning run's duration, s (a quick look)."),
             warmup: Optional[float] = typer.Option(None, "--warmup", help="Override the KPI warm-up, s (default with --duration: min(30, duration / 3))."),
             tuned_dir: Optional[Path] = typer.Option(None, "--tuned-dir", help="Where <controller>.yaml goes (default scenarios/tuned)."),
             max_runs: Optional[int] = typer.Option(None, "--max-runs", help="Compute at most N runs now (rerun to resume).")) -> None:
    """Tune a controller's free parameters (and its allocation's) by the one protocol of
    scenarios/tuning/tune.yaml: space-filling design + evolution strategy on the sweep engine
    (resumable: rerun the same command), objective the paper's equally weighted KPIs, constraints
    min separation >= d_safe and no contact. Writes scenarios/tuned/<controller>.yaml when complete."""
    from testbed.studies.tune import tune

    try:
        seed_list = [int(x) for x in seeds.split(",") if x.strip()] if seeds else None
    except ValueError:
        _fail(f"--seeds {seeds!r}: expected comma-separated integers")
    _at_least("--workers", workers, 1)
    _at_least("--budget", budget, 1)
    _at_least("--max-runs", max_runs, 0)
    for flag, v in (("--duration", duration), ("--warmup", warmup)):
        if v is not None and not 0 < v < float("inf"):
            _fail(f"{flag} {v}: must be a finite number > 0 s")
    _out_dir(out)
    if tuned_dir is not None:
        _out_dir(tuned_dir, "--tuned-dir")
    _sweep_log_lines()
    cmd = "testbed tune " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else f"testbed tune {controller}"
    res = tune(controller, out, spec, budget, workers, scheduler, seed_list,        # TuneError: one line, exit 2
               duration, warmup, tuned_dir, max_runs, progress=True, echo=typer.echo, command=cmd)
    b = res.best
    typer.echo(f"tune {controller}: {len(res.candidates)} candidates, {res.runs_ran} runs computed, "
               f"{res.runs_skipped} found finished, {res.wall_time_s:.0f} s")
    if not res.complete:
        typer.echo(f"tune {controller}: incomplete; rerun the same command to resume")
        raise typer.Exit(1)
    d = res.default
    typer.echo(f"hand-set score {d['score']:.3f} (feasible {d['feasible']}), tuned {b['score']:.3f} "
               f"({b['label']}, feasible {b['feasible']})")
    typer.echo(f"wrote {res.tuned_path} and {res.out_dir / 'report.md'}")


@app.command()
def demo(out: Path = typer.Option(Path("out/demo"), "--out", help="Output folder."),
         seed: int = typer.Option(0, help="Seed of the random thrust sequence.")) -> None:
    """Open-loop demo: plant against design model under a random thrust sequence; writes a plot."""
    from testbed.reports.demo import run_demo

    if seed < 0:
        raise TestbedError(f"--seed {seed}: must be >= 0")
    _out_dir(out)
    paths = run_demo(out, seed)
    for p in paths:
        typer.echo(f"wrote {p}")


@app.command("campaign")
def campaign_cmd(out: Path = typer.Option(..., "--out", help="Output folder (variants/, records.sqlite, records.parquet, report.md, summary.json)."),
                 variants: Optional[int] = typer.Option(None, "--variants", help="Number of sampled variants (default 200)."),
                 seed: Optional[int] = typer.Option(None, "--seed", help="Seed of the sampling (default 0)."),
                 vessels: Optional[str] = typer.Option(None, "--vessels", help="Number of vessels MIN-MAX (default 3-10)."),
                 duration: Optional[str] = typer.Option(None, "--duration", help="Run length MIN-MAX, s (default 60-120)."),
                 maps: Optional[str] = typer.Option(None, "--maps", help="Comma-separated: canal_bridge,marineterrein (default both)."),
                 spec: Optional[Path] = typer.Option(None, "--spec", help="Campaign YAML (fields of testbed.studies.campaign.CampaignSpec); options override it."),
                 set_: Optional[list[str]] = typer.Option(None, "--set", help="dotted.key=value on every variant, e.g. guidance.follower.spacing=time (repeatable)."),
                 workers: Optional[int] = typer.Option(1, "--workers", help="Worker processes (default 1)."),
                 scheduler: Optional[str] = typer.Option(None, "--scheduler", callback=_check_scheduler,
                                                         help="Dask: local | tcp://HOST:PORT (default: a process pool)."),
                 max_runs: Optional[int] = typer.Option(None, "--max-runs", help="Start at most N runs now (the rest on the next call)."),
                 only: Optional[str] = typer.Option(None, "--only", help="Comma-separated variant names or indices: run only these.")) -> None:
    """Randomised safety campaign on the sweep engine (resumable, Dask-capable): sampled formation
    scenarios, a safety table (contacts, min separation vs d_safe, time below d_safe, fallbacks by
    kind) and the command reproducing each failure."""
    import logging

    from testbed.studies.campaign import load_spec, run_campaign

    def _range(text, name, cast):
        if text is None:
            return None
        lo, sep, hi = text.partition("-")
        try:
            return (cast(lo), cast(hi if sep else lo))
        except ValueError:
            _fail(f"--{name} {text!r}: expected MIN-MAX")

    _at_least("--workers", workers, 1)
    _at_least("--max-runs", max_runs, 0)
    _at_least("--variants", variants, 1)
    _out_dir(out)
    lg = logging.getLogger("testbed")        # the sweep's progress lines; not other libraries' logs
    if not lg.handlers:
        h = logging.StreamHandler()
        h.setFormatter(logging.Formatter("%(message)s"))
        lg.addHandler(h)
        lg.setLevel(logging.INFO)
        lg.propagate = False
    # a bad spec or study: TestbedError (one line, exit 2) before anything is written
    sp = load_spec(spec, variants=variants, seed=seed, vessels=_range(vessels, "vessels", int),
                   duration=_range(duration, "duration", float),
                   maps=[m.strip() for m in maps.split(",") if m.strip()] if maps else None,
                   overrides=list(set_) if set_ else None)
    res, summary = run_campaign(sp, out, workers=workers, scheduler=scheduler, progress=True,
                                max_runs=max_runs, only=[o.strip() for o in only.split(",")] if only else None)
    typer.echo(f"wrote {out / 'report.md'}")
    share = summary["share_without_vessel_contact"]
    typer.echo(f"{res.ran} ran, {res.skipped} skipped, {res.remaining} remaining; "
               f"{summary['runs_without_vessel_contact']}/{summary['runs']} runs without a hull-hull contact"
               + (f" ({100 * share:.1f} %)" if share is not None else "")
               + f"; {len(summary['failures'])} failing")
    for f in summary["failures"]:
        typer.echo(f"  FAIL {f['name']}: contacts {f['vessel_contacts']}/{f['wall_contacts']}/{f['obstacle_contacts']}, "
                   f"min separation {f['min_separation']}: {f['command']}")
    if res.interrupted:
        typer.echo(f"interrupted ({res.interrupted}): {res.abandoned} run(s) in flight abandoned, a resume reruns them")
        raise typer.Exit(INTERRUPTED)
    raise typer.Exit(0 if res.complete and not summary["failures"] else 1)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:          # outside a command (typer turns one inside into exit 130)
        sys.exit(INTERRUPTED)


if __name__ == "__main__":
    main()
