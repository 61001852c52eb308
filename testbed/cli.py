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
    out: Path = typer.Option(..., "--out", help="Output CSV t,x,y,psi,u,v,r."),
    physics_dt: Optional[float] = typer.Option(None, "--physics-dt", help="Physics step, s (default: plant default)."),
) -> None:
    """Open-loop replay of a thrust sequence on the plant."""
    from testbed.replay import InputError, read_thrust_csv, replay as run_replay, write_state_csv

    try:
        try:
            init = [float(v) for v in initial.split(",")]
        except ValueError:
            raise InputError(f"--initial {initial!r}: expected 6 numbers x,y,psi,u,v,r") from None
        if len(init) != 6:
            raise InputError(f"--initial {initial!r}: expected 6 numbers x,y,psi,u,v,r")
        if physics_dt is not None and not physics_dt > 0:
            raise InputError(f"--physics-dt {physics_dt}: must be > 0 s")
        times, u = read_thrust_csv(thrust)
        rows = run_replay(times, u, duration, dt, plant, init, timestep=physics_dt, seed=seed)
    except InputError as exc:
        _fail(str(exc))
    write_state_csv(rows, out)
    typer.echo(f"wrote {out} ({len(rows)} rows)")


@bench_app.command("plant")
def bench_plant(json_file: Optional[Path] = typer.Option(None, "--json", help="Write the figures here."),
                steps: int = typer.Option(2000, help="Steps per round."),
                rounds: int = typer.Option(7, help="Interleaved rounds.")) -> None:
    """Steps/s of the plant with hydrodynamics vs the same MJCF bare, 1, 3 and 10 vessels."""
    from testbed import bench_plant as bp

    res = bp.run(steps=steps, rounds=rounds)
    for n, r in res["vessels"].items():
        typer.echo(f"{n:>3} vessel(s): bare {r['bare_steps_per_s']:9.0f} steps/s   "
                   f"plant {r['plant_steps_per_s']:9.0f} steps/s   ratio {r['ratio']:.3f}")
    res["field"] = bp.run_field(rounds=max(3, rounds // 2))
    for n, r in res["field"].items():
        typer.echo(f"{n:>3} vessel(s), runner loop: nominal {r['nominal_steps_per_s']:9.0f} steps/s   "
                   f"field preset {r['field_steps_per_s']:9.0f} steps/s   cost {r['cost_ratio']:.2f}x "
                   f"(+ EKF {r['ekf_ms_per_vessel_second']:.1f} ms per vessel-second)")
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
            typer.echo(f"{k:>6}: median {res[k]['median_ms']:8.3f} ms   p99 {res[k]['p99_ms']:8.3f} ms")
    for row in res.get("milp_scaling", []):
        typer.echo(f"  milp points={row['points']:>3} horizon={row['horizon']:>3}: "
                   f"median {row['median_ms']:8.2f} ms  p99 {row['p99_ms']:8.2f} ms")
    if json_file:
        _write_json_atomic(res, json_file)


def _load_scenario(scenario: str, seed: Optional[int], overrides: list[str]):
    from testbed.scenario import ScenarioError, load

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
    from testbed.scenario import ScenarioError, load, registry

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
    from testbed.scenario import schema_text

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
    from testbed.runner import run_scenario

    sc, text = _load_scenario(scenario, seed, set_)
    out_dir = out or Path("runs") / sc.name
    res = run_scenario(sc, text, out_dir, progress=True)
    k = res.kpis
    typer.echo(f"{sc.name}: status {res.status}, sim {k['sim_time_s']:.1f} s in {k['wall_time_s']:.1f} s "
               f"(x{k['real_time_factor']:.1f} real time); min separation {k['min_separation']:.2f} m; "
               f"contacts vessel {k['vessel_contacts']} wall {k['wall_contacts']} obstacle {k['obstacle_contacts']}")
    if video:
        from testbed.render import RenderError, render_run

        try:
            render_run(out_dir / "run.mcap", out_dir / "video.mp4")
        except RenderError as exc:
            _fail(str(exc), 1)
    typer.echo(f"wrote {out_dir}")
    raise typer.Exit(res.exit_code)


@app.command()
def rerun(mcap: Path = typer.Argument(..., help="A run.mcap written by testbed run."),
          out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default: <mcap dir>/rerun).")) -> None:
    """Rerun a logged run exactly, from the scenario YAML and seed stored in its metadata."""
    from testbed.log_reader import read_run
    from testbed.runner import run_scenario
    from testbed.scenario import Scenario, ScenarioError, check_semantics
    import yaml

    if not mcap.is_file():
        _fail(f"{mcap}: no such file")
    rec = read_run(mcap)
    text = rec.metadata.get("scenario_yaml")
    if not text:
        _fail(f"{mcap}: metadata 'run' has no scenario_yaml")
    try:
        sc = Scenario.model_validate(yaml.safe_load(text))
        check_semantics(sc, str(mcap))
    except (ScenarioError, ValueError) as exc:
        _fail(f"{mcap}: stored scenario invalid: {exc}")
    out_dir = out or mcap.parent / "rerun"
    res = run_scenario(sc, text, out_dir, progress=True)
    typer.echo(f"reran {sc.name} seed {sc.seed} into {out_dir}: status {res.status}")
    raise typer.Exit(res.exit_code)


@app.command()
def reproduce(out: Path = typer.Option(Path("out/reproduce"), "--out", help="Output folder."),
              only: Optional[str] = typer.Option(None, "--only", help="Comma-separated subset, e.g. S1,S2."),
              duration: Optional[float] = typer.Option(None, "--duration", help="Override every test's duration, s."),
              video: bool = typer.Option(False, "--video", help="Also render a video per test (640x360, 8x).")) -> None:
    """Run S1-S6 and E2-E6 and write report.md beside the paper's numbers (a still per test)."""
    from testbed.reproduce import reproduce as run_all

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
    from testbed.render import RenderError, render_run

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
    from testbed.render import bench_render as br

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
    from testbed.regress import RegressionError, regress as run_regress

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

    from testbed.study import StudyError
    from testbed.sweep import sweep

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        res = sweep(study, out, workers=workers, scheduler=scheduler, progress=True, max_runs=max_runs)
    except StudyError as exc:
        _fail(str(exc))
    except RuntimeError as exc:
        _fail(str(exc), 1)
    if not no_report and res.records:
        from testbed.study_report import report

        typer.echo(f"wrote {report(out)}")
    typer.echo(f"{res.ran} ran, {res.skipped} skipped, {res.remaining} remaining, {res.failed} failing "
               f"({res.runs_per_minute:.1f} runs/min)")
    raise typer.Exit(0 if res.complete else 1)


@app.command()
def demo(out: Path = typer.Option(Path("out/demo"), "--out", help="Output folder."),
         seed: int = typer.Option(0, help="Seed of the random thrust sequence.")) -> None:
    """Open-loop demo: plant against design model under a random thrust sequence; writes a plot."""
    from testbed.demo import run_demo

    paths = run_demo(out, seed)
    for p in paths:
        typer.echo(f"wrote {p}")


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
