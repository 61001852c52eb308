"""The ``testbed`` command line (typer). Bad input: one-line error, exit code 2, no output."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Roboat formation-control testbed: MuJoCo plant, controllers, scenarios.")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks (ratios measured side by side).")
app.add_typer(bench_app, name="bench")


def _fail(msg: str, code: int = 2) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def _write_json_atomic(obj: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        json.dump(obj, fh, indent=2)
    os.replace(tmp, path)


@app.command()
def replay(
    thrust: Path = typer.Option(..., "--thrust", help="CSV with header t,u1,u2,u3,u4 (s, N)."),
    duration: float = typer.Option(..., "--duration", help="Length of the replay, s."),
    dt: float = typer.Option(0.1, "--dt", help="Output interval, s."),
    plant: str = typer.Option("nominal", "--plant", help="Plant fidelity: nominal or field."),
    seed: int = typer.Option(0, "--seed", help="Seed of the field plant's disturbances."),
    initial: str = typer.Option("0,0,0,0,0,0", "--initial", help="x,y,psi,u,v,r (NED, SI)."),
    out: Path = typer.Option(..., "--out", help="Output CSV t,x,y,psi,u,v,r (or an MCAP run log if it ends in .mcap)."),
    physics_dt: Optional[float] = typer.Option(None, "--physics-dt", help="Physics step, s (default: plant default)."),
    field_effects: Optional[str] = typer.Option(None, "--field-effects", help="With --plant field: the preset's effects to switch on, a subset of current,wind,thrusters (default all)."),
    with_thrust: bool = typer.Option(False, "--with-thrust", help="CSV output: add columns u1..u4 (the input of testbed identify)."),
) -> None:
    """Open-loop replay of a thrust sequence on the plant."""
    from testbed.sim.replay import (InputError, read_thrust_csv, replay as run_replay, write_state_csv,
                                write_state_mcap)

    try:
        try:
            init = [float(v) for v in initial.split(",")]
        except ValueError:
            raise InputError(f"--initial {initial!r}: expected 6 numbers x,y,psi,u,v,r") from None
        if len(init) != 6:
            raise InputError(f"--initial {initial!r}: expected 6 numbers x,y,psi,u,v,r")
        if physics_dt is not None and not physics_dt > 0:
            raise InputError(f"--physics-dt {physics_dt}: must be > 0 s")
        effects = None
        if field_effects is not None:
            effects = tuple(e.strip() for e in field_effects.split(",") if e.strip())
        times, u = read_thrust_csv(thrust)
        rows, u_out = run_replay(times, u, duration, dt, plant, init, timestep=physics_dt, seed=seed,
                                 effects=effects, return_thrust=True)
    except InputError as exc:
        _fail(str(exc))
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
    kind: str = typer.Option("multisine", "--kind", help="multisine or prbs."),
    seed: int = typer.Option(0, "--seed", help="Seed (phases of the multisine, shifts of the PRBS)."),
    amplitude: Optional[float] = typer.Option(None, "--amplitude", help="Largest thruster peak as a fraction of the thrust limit (default 0.3 multisine, 0.2 prbs)."),
    dt: float = typer.Option(0.1, "--dt", help="Row interval, s (use the replay's --dt)."),
    band: str = typer.Option("0.01,0.5", "--band", help="Multisine band f_min,f_max, Hz."),
    clock: float = typer.Option(1.0, "--clock", help="PRBS bit time, s."),
    model: str = typer.Option("roboat", "--model", help="Vessel model folder (thrust limits, geometry)."),
) -> None:
    """Excitation for identification runs: multisine or PRBS per thruster, seeded, within the thrust limits."""
    from testbed.identify.excitation import ExcitationError, excitation, write_thrust_csv

    try:
        try:
            f_min, f_max = (float(x) for x in band.split(","))
        except ValueError:
            raise ExcitationError(f"--band {band!r}: expected f_min,f_max in Hz") from None
        times, u = excitation(kind, duration, seed, dt, amplitude, model, f_min=f_min, f_max=f_max, clock=clock)
    except (ExcitationError, FileNotFoundError) as exc:
        _fail(str(exc))
    write_thrust_csv(times, u, out)
    typer.echo(f"wrote {out} ({len(times)} rows, {kind}, seed {seed}, peak {abs(u).max():.2f} N)")


@app.command()
def identify(
    log: Path = typer.Argument(..., help="MCAP from testbed run/replay, or CSV t,x,y,psi,u1,u2,u3,u4[,u,v,r]."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default <log dir>/identify_<log name>)."),
    vessel: Optional[str] = typer.Option(None, "--vessel", help="MCAP with several vessels: which one (default the first)."),
    options: Optional[str] = typer.Option(None, "--options", help="Extra parameters: quadratic,thrust-gain."),
    output_error: bool = typer.Option(False, "--output-error", help="Refine by output error (simulation); its interval then is the reported one."),
    bootstrap: int = typer.Option(200, "--bootstrap", help="Moving-block bootstrap resamples of the LS interval (0: none)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the bootstrap."),
    window: Optional[float] = typer.Option(None, "--window", help="Differentiator window, s (default: chosen from the log's noise)."),
    segment: float = typer.Option(10.0, "--segment", help="Output-error segment length, s."),
) -> None:
    """Fit the 3-DOF design model to a log: params.json, estimate.json and report.md."""
    from testbed.identify.fit import DiffSettings, IdentifyError, identify as run_identify, load_log, parse_options
    from testbed.identify.report import write_outputs

    try:
        opts = parse_options(options)
        if bootstrap < 0:
            raise IdentifyError(f"--bootstrap {bootstrap}: must be >= 0")
        if window is not None and not window > 0:
            raise IdentifyError(f"--window {window}: must be > 0 s")
        if not segment > 0:
            raise IdentifyError(f"--segment {segment}: must be > 0 s")
        data = load_log(log, vessel, opts)
        res = run_identify(data, opts, output_error, bootstrap, seed,
                           None if window is None else DiffSettings(window), segment)
    except IdentifyError as exc:
        _fail(str(exc))
    out_dir = out or log.parent / f"identify_{log.stem}"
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

    if seeds < 1 or workers < 1 or duration <= 0 or bootstrap < 0:
        _fail("--seeds and --workers must be >= 1, --duration > 0, --bootstrap >= 0")
    report = run_study(out, seeds, excitation_seed, duration, workers, bootstrap, not no_s3, s3_duration,
                       echo=typer.echo)
    typer.echo(f"wrote {report}")


@bench_app.command("plant")
def bench_plant(json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here."),
                steps: int = typer.Option(2000, help="Steps per round."),
                rounds: int = typer.Option(7, help="Interleaved rounds.")) -> None:
    """Steps/s of the plant with hydrodynamics vs the same MJCF bare, 1, 3 and 10 vessels."""
    from testbed.bench import plant as bp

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


@bench_app.command("controllers")
def bench_controllers(json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here.")) -> None:
    """Median and p99 solve times of NMPC, FL-MPC + allocation, MILP and PI on the design model."""
    from controllers import bench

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
    from testbed.scenario.schema import ScenarioError, load

    ov = list(overrides or [])
    if seed is not None:
        ov.append(f"seed={seed}")
    try:
        return load(scenario, ov)
    except ScenarioError as exc:
        _fail(str(exc))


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
        out.write_text(text)
    else:
        typer.echo(text)


@app.command()
def run(scenario: str = typer.Argument(..., help="Registry name (testbed list) or a YAML path."),
        out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default runs/<name>)."),
        seed: Optional[int] = typer.Option(None, "--seed", help="Override the scenario seed."),
        set_: list[str] = typer.Option([], "--set", help="dotted.key=value override (repeatable)."),
        video: bool = typer.Option(False, "--video", help="Render video.mp4 at the end.")) -> None:
    """Run a scenario: run.mcap, kpis.json and plots in the output folder."""
    from testbed.sim.runner import run_scenario

    sc, text = _load_scenario(scenario, seed, set_)
    out_dir = out or Path("runs") / sc.name
    res = run_scenario(sc, text, out_dir, progress=True)
    k = res.kpis
    typer.echo(f"{sc.name}: status {res.status}, sim {k['sim_time_s']:.1f} s in {k['wall_time_s']:.1f} s "
               f"(x{k['real_time_factor']:.1f} real time); min separation {k['min_separation']:.2f} m; "
               f"contacts vessel {k['vessel_contacts']} wall {k['wall_contacts']} obstacle {k['obstacle_contacts']}")
    if video:
        from testbed.viz.render import RenderError, render_run

        try:
            render_run(out_dir / "run.mcap", out_dir / "video.mp4")
        except RenderError as exc:
            _fail(str(exc), 1)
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

    from testbed.logs.log_reader import read_run
    from testbed.sim.runner import run_scenario
    from testbed.scenario.schema import (Scenario, ScenarioError, check_semantics, describe_validation_error,
                                         outside_code)
    import yaml

    if not mcap.is_file():
        _fail(f"{mcap}: {'not a file' if mcap.exists() else 'no such file'}")
    try:
        rec = read_run(mcap)
    except OSError as exc:
        _fail(f"{mcap}: cannot read: {exc.strerror or exc}")
    except Exception as exc:          # not an MCAP file, or one the reader cannot make sense of
        why = str(exc).removeprefix(f"{mcap}: ") or type(exc).__name__
        _fail(f"{mcap}: not a readable run log: {why}")
    if not rec.complete:
        _fail(f"{mcap}: not a complete run log ({rec.error}); only a finished testbed run can be rerun")
    text = rec.metadata.get("scenario_yaml")
    if not text:
        _fail(f"{mcap}: metadata 'run' has no scenario_yaml (not a log written by testbed run)")
    try:                              # schema only: check_semantics would import controller code
        sc = Scenario.model_validate(yaml.safe_load(text))
    except ValidationError as exc:
        _fail(f"{mcap}: stored scenario invalid: {describe_validation_error(exc)}")
    except (yaml.YAMLError, ValueError) as exc:
        _fail(f"{mcap}: stored scenario invalid: {exc}")
    specs = outside_code(sc)
    if specs and not trust_code:
        _fail(f"{mcap}: the stored scenario names outside controller code: {', '.join(specs)}; "
              "rerunning imports and runs it: give --trust-code to run it (only for logs you trust)")
    try:
        check_semantics(sc, str(mcap))
    except (ScenarioError, ValueError) as exc:
        _fail(f"{mcap}: stored scenario invalid: {exc}")
    out_dir = out or mcap.parent / "rerun"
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

    st = None
    if settings is not None:
        src, text = "--settings", settings
        if not settings.lstrip().startswith("{") and Path(settings).is_file():
            src = settings
            try:
                text = Path(settings).read_text()
            except (OSError, UnicodeDecodeError) as exc:
                _fail(f"{settings}: cannot read: {exc}")
        try:
            st = json.loads(text)
        except json.JSONDecodeError as exc:
            _fail(f"{src}: not valid JSON: {exc}")
        if not isinstance(st, dict):
            _fail(f"{src}: expected a JSON object of settings, got {type(st).__name__}")
    from controllers.fossen import FossenParams
    from testbed.resources import vessel_dir

    params = FossenParams.from_yaml(vessel_dir("roboat") / "params.yaml")
    try:
        report = conformance.check_controller(spec, st, params)
    except ControllerSpecError as exc:
        _fail(str(exc))
    except (ValueError, TypeError) as exc:
        _fail(f"--settings: {exc}")
    typer.echo(report.table())
    if json_file:
        _write_json_atomic(report.to_dict(), json_file)
    if not report.passed:
        typer.echo(f"error: {spec}: failed check(s): {', '.join(report.failed_checks)}", err=True)
        raise typer.Exit(1)


@app.command()
def reproduce(out: Path = typer.Option(Path("out/reproduce"), "--out", help="Output folder."),
              only: Optional[str] = typer.Option(None, "--only", help="Comma-separated subset, e.g. S1,S2."),
              duration: Optional[float] = typer.Option(None, "--duration", help="Override every test's duration, s."),
              video: bool = typer.Option(False, "--video", help="Also render a video per test (640x360, 8x).")) -> None:
    """Run S1-S6 and E2-E6 and write report.md beside the paper's numbers (a still per test)."""
    from testbed.reports.reproduce import reproduce as run_all

    tests = only.split(",") if only else None
    report = run_all(out, tests, duration, video)
    typer.echo(f"wrote {report}")


@app.command()
def render(mcap: Path = typer.Argument(..., help="A run.mcap written by testbed run."),
           out: Path = typer.Option(Path("video.mp4"), "--out", help="Output MP4 (H.264)."),
           camera: str = typer.Option("overview", "--camera", help="overview | top | chase:VESSEL"),
           size: str = typer.Option("1280x720", "--size", help="WIDTHxHEIGHT in pixels"),
           fps: int = typer.Option(30, "--fps", help="Frames per second of the video"),
           speed: float = typer.Option(4.0, "--speed", help="Simulated seconds per video second")) -> None:
    """Render a logged run offscreen (MuJoCo, EGL or OSMesa) from its states, without physics."""
    from testbed.viz.render import RenderError, render_run

    if not mcap.is_file():
        _fail(f"{mcap}: no such file")
    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError:
        _fail(f"--size {size!r}: expected WIDTHxHEIGHT, e.g. 1280x720")
    if fps <= 0 or speed <= 0 or w <= 0 or h <= 0:
        _fail("--fps, --speed and --size must be positive")
    try:
        info = render_run(mcap, out, camera=camera, size=(w, h), fps=fps, speed=speed)
    except ValueError as exc:
        _fail(str(exc))
    except RenderError as exc:
        _fail(str(exc), 1)
    typer.echo(f"wrote {out} ({info.get('frames', '?')} frames)")


@bench_app.command("render")
def bench_render(mcap: Optional[Path] = typer.Argument(None, help="Run to render (default: a short S1 run)."),
                 json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here.")) -> None:
    """Rendering frames/s at 640x480 and 1280x720 (render only, and render + encode)."""
    from testbed.viz.render import bench_render as br

    res = br(mcap)
    typer.echo(json.dumps(res, indent=2, default=str))
    if json_file:
        _write_json_atomic(res, json_file)


@app.command()
def regress(update: bool = typer.Option(False, "--update", help="Rewrite the baselines in scenarios/regression/baselines/ and print the diff against the old ones."),
            only: Optional[str] = typer.Option(None, "--only", help="Comma-separated entries of the set, e.g. S1,fault_solver."),
            out: Path = typer.Option(Path("out/regress"), "--out", help="Runs and summary.md go here."),
            artifacts: Optional[Path] = typer.Option(None, "--artifacts", help="Keep run.mcap and a video of each failing scenario here.")) -> None:
    """Run the regression set (scenarios/regression/set.yaml) and compare with the committed baselines."""
    from testbed.regression.regress import RegressionError, regress as run_regress

    try:
        report = run_regress(update=update, only=only, out_dir=out, artifacts_dir=artifacts, echo=typer.echo)
    except RegressionError as exc:
        _fail(str(exc))
    raise typer.Exit(report.exit_code)


@app.command("sweep")
def sweep_cmd(study: Path = typer.Argument(..., help="Study YAML (scenarios/studies/)."),
              out: Path = typer.Option(..., "--out", help="Output folder (records.sqlite, records.parquet, report.md)."),
              workers: Optional[int] = typer.Option(None, "--workers", help="Worker processes (default: CPU count)."),
              scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask: 'local' or tcp://host:port."),
              max_runs: Optional[int] = typer.Option(None, "--max-runs", help="Start at most N runs now."),
              no_report: bool = typer.Option(False, "--no-report", help="Skip report.md.")) -> None:
    """Model-mismatch sweep: plan, run in parallel (resumable), export Parquet, write report.md."""
    import logging

    from testbed.studies.study import StudyError
    from testbed.studies.sweep import sweep

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        res = sweep(study, out, workers=workers, scheduler=scheduler, progress=True, max_runs=max_runs)
    except StudyError as exc:
        _fail(str(exc))
    except RuntimeError as exc:
        _fail(str(exc), 1)
    if not no_report and res.records:
        from testbed.studies.report import report

        typer.echo(f"wrote {report(out)}")
    typer.echo(f"{res.ran} ran, {res.skipped} skipped, {res.remaining} remaining, {res.failed} failing "
               f"({res.runs_per_minute:.1f} runs/min)")
    raise typer.Exit(0 if res.complete else 1)


@app.command()
def demo(out: Path = typer.Option(Path("out/demo"), "--out", help="Output folder."),
         seed: int = typer.Option(0, help="Seed of the random thrust sequence.")) -> None:
    """Open-loop demo: plant against design model under a random thrust sequence; writes a plot."""
    from testbed.reports.demo import run_demo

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
                 scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask: 'local' or tcp://host:port."),
                 max_runs: Optional[int] = typer.Option(None, "--max-runs", help="Start at most N runs now (the rest on the next call)."),
                 only: Optional[str] = typer.Option(None, "--only", help="Comma-separated variant names or indices: run only these.")) -> None:
    """Randomised safety campaign on the sweep engine (resumable, Dask-capable): sampled formation
    scenarios, a safety table (contacts, min separation vs d_safe, time below d_safe, fallbacks by
    kind) and the command reproducing each failure."""
    import logging

    from testbed.studies.campaign import CampaignError, load_spec, run_campaign
    from testbed.studies.study import StudyError

    def _range(text, name, cast):
        if text is None:
            return None
        lo, sep, hi = text.partition("-")
        try:
            return (cast(lo), cast(hi if sep else lo))
        except ValueError:
            _fail(f"--{name} {text!r}: expected MIN-MAX")

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        sp = load_spec(spec, variants=variants, seed=seed, vessels=_range(vessels, "vessels", int),
                       duration=_range(duration, "duration", float),
                       maps=[m.strip() for m in maps.split(",") if m.strip()] if maps else None,
                       overrides=list(set_) if set_ else None)
        res, summary = run_campaign(sp, out, workers=workers, scheduler=scheduler, progress=True,
                                    max_runs=max_runs, only=[o.strip() for o in only.split(",")] if only else None)
    except (CampaignError, StudyError) as exc:
        _fail(str(exc))
    except RuntimeError as exc:
        _fail(str(exc), 1)
    typer.echo(f"wrote {out / 'report.md'}")
    share = summary["share_without_vessel_contact"]
    typer.echo(f"{res.ran} ran, {res.skipped} skipped, {res.remaining} remaining; "
               f"{summary['runs_without_vessel_contact']}/{summary['runs']} runs without a hull-hull contact"
               + (f" ({100 * share:.1f} %)" if share is not None else "")
               + f"; {len(summary['failures'])} failing")
    for f in summary["failures"]:
        typer.echo(f"  FAIL {f['name']}: contacts {f['vessel_contacts']}/{f['wall_contacts']}/{f['obstacle_contacts']}, "
                   f"min separation {f['min_separation']}: {f['command']}")
    raise typer.Exit(0 if res.complete and not summary["failures"] else 1)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
