"""The conformance battery (controllers/conformance.py, ``testbed check-controller``): every
registered controller and the example LQR pass it; deliberately broken controllers fail
it, named by the check they break."""

import json
import math
import textwrap

import numpy as np
import pytest

from conftest import ROOT, run_cli
from controllers import conformance
from controllers.conformance import check_controller
from controllers.protocol import ControlOutput, Diagnostics
from controllers.registry import ControllerSpecError, controller_names

LQR_SPEC = f"{ROOT / 'examples/custom_controller/lqr_controller.py'}:LQRTracker"
CHECKS = ["constructs", "thrust_within_limits", "reset_repeats", "nonfinite_observation",
          "nonfinite_reference", "forced_failure", "thruster_report", "tracks_line", "tracks_circle", "solve_time"]


def _assert_conforms(rep):
    assert [c.name for c in rep.checks] == CHECKS
    assert rep.passed, rep.table()
    assert rep.check("thrust_within_limits").figure <= conformance.THRUST_TOL      # N
    assert rep.check("reset_repeats").figure <= conformance.REPEAT_TOL             # N
    assert rep.check("nonfinite_observation").figure == 0                          # failing cases
    assert rep.check("nonfinite_reference").figure == 0
    for name in ("tracks_line", "tracks_circle"):
        assert rep.check(name).figure <= conformance.POS_RMSE_TOL, rep.check(name).detail   # m
    assert rep.check("solve_time").passed is None             # reported, never pass/fail
    st = rep.solve_time
    assert st["n"] > 0 and st["median_ms"] <= st["p99_ms"] <= st["max_ms"]


@pytest.mark.parametrize("spec", controller_names())
def test_registered_controllers_conform(spec):
    """Every built-in and installed plug-in controller passes the whole battery."""
    _assert_conforms(check_controller(spec))


def test_example_lqr_conforms_by_file_spec():
    rep = check_controller(LQR_SPEC)
    _assert_conforms(rep)
    assert rep.check("forced_failure").passed is True          # it is FaultInjectable
    assert rep.controller["name"] == "lqr" and rep.controller["horizon"] == 4


# --- deliberately broken controllers -----------------------------------------------------------

class _Base:
    name, horizon, ts = "broken", 2, 0.5

    def __init__(self, params, settings):
        self.p = params

    def reset(self):
        pass

    def _track(self, obs, ref):
        """A body-frame PD on row 0 with feed-forward of row 1 (tracks well on its own)."""
        eta, nu = np.asarray(obs.eta, float), np.asarray(obs.nu, float)
        c, s = math.cos(eta[2]), math.sin(eta[2])
        d = ref[0, :2] - eta[:2]
        v = (ref[1, :2] - ref[0, :2]) / self.ts
        e = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1],
                      (ref[0, 2] - eta[2] + math.pi) % (2 * math.pi) - math.pi])
        nu_c = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1],
                         ((ref[1, 2] - ref[0, 2] + math.pi) % (2 * math.pi) - math.pi) / self.ts]) + e
        tau = np.array([30.0, 40.0, 6.0]) * (nu_c - nu) + np.array([self.p.Xu, self.p.Yv, self.p.Nr]) * nu_c
        return np.linalg.pinv(self.p.B) @ tau


class OutOfBounds(_Base):
    """Never clips: 1.5x the thrust it wants, beyond the limits whenever that is large."""

    def compute(self, obs, ref):
        if not (np.all(np.isfinite(obs.eta)) and np.all(np.isfinite(obs.nu)) and np.all(np.isfinite(ref))):
            return ControlOutput(np.zeros(4), Diagnostics(failed=True, fallback="zero_thrust"))
        return ControlOutput(1.5 * self._track(obs, ref) + np.array([25.0, 0, 0, 0]), Diagnostics())


class RaisesOnNaN(_Base):
    """Clips, but raises on a NaN observation instead of falling back."""

    def compute(self, obs, ref):
        if not (np.all(np.isfinite(obs.eta)) and np.all(np.isfinite(obs.nu))):
            raise ValueError("NaN in the observation")
        if not np.all(np.isfinite(ref)):
            return ControlOutput(np.zeros(4), Diagnostics(failed=True, fallback="zero_thrust"))
        return ControlOutput(np.clip(self._track(obs, ref), self.p.thrust_min, self.p.thrust_max),
                             Diagnostics())


class KeepsReport(_Base):
    """Takes thruster reports (scales its thrust by the working share) but reset() keeps
    the report: a repeat after reset() is not the fresh controller."""

    def __init__(self, params, settings):
        super().__init__(params, settings)
        self.k = 1.0

    def thruster_status(self, status):
        self.k = float(np.mean(status.effectiveness))

    def compute(self, obs, ref):
        if not (np.all(np.isfinite(obs.eta)) and np.all(np.isfinite(obs.nu)) and np.all(np.isfinite(ref))):
            return ControlOutput(np.zeros(4), Diagnostics(failed=True, fallback="zero_thrust"))
        return ControlOutput(np.clip(self.k * self._track(obs, ref), self.p.thrust_min, self.p.thrust_max),
                             Diagnostics())


def test_battery_names_a_thruster_report_that_outlives_reset():
    rep = check_controller(f"{__name__}:KeepsReport")
    assert rep.failed_checks == ["thruster_report"], rep.table()
    assert "reset() kept the report" in rep.check("thruster_report").detail
    assert rep.check("thruster_report").figure > 1e-3            # N
    for spec in ("flmpc", "pi"):                                # the built-ins that take reports
        assert check_controller(spec).check("thruster_report").passed is True


def test_battery_names_thrust_out_of_bounds():
    rep = check_controller(f"{__name__}:OutOfBounds")
    assert "thrust_within_limits" in rep.failed_checks
    assert rep.check("thrust_within_limits").figure >= 5.0     # N beyond the 20 N limit (offset 25 N)
    assert "nonfinite_observation" not in rep.failed_checks


def test_battery_names_exception_on_nan_observation():
    rep = check_controller(f"{__name__}:RaisesOnNaN")
    assert rep.failed_checks == ["nonfinite_observation"], rep.table()
    chk = rep.check("nonfinite_observation")
    assert chk.figure == 12 and "raised ValueError" in chk.detail
    assert rep.check("forced_failure").status == "n/a" and rep.check("forced_failure").passed is None
    assert rep.check("thruster_report").status == "n/a"


def test_bad_spec_and_bad_settings_raise():
    with pytest.raises(ControllerSpecError, match="unknown controller"):
        check_controller("no_such_controller")
    with pytest.raises(ValueError, match="unknown field"):
        check_controller("pi", {"no_such_field": 1})


# --- the CLI --------------------------------------------------------------------------------------

BROKEN_FILE = textwrap.dedent('''
    import numpy as np
    from controllers.protocol import ControlOutput, Diagnostics

    class Overdrive:
        """Full thrust ahead beyond the limits, whatever it is asked."""
        name, horizon, ts = "overdrive", 1, 0.5

        def __init__(self, params, settings):
            self.limit = params.thrust_max

        def reset(self):
            pass

        def compute(self, obs, reference):
            return ControlOutput(np.full(4, 2.0 * self.limit), Diagnostics(failed=True, fallback="none"))
''')


def test_cli_check_controller_exit_codes(tmp_path):
    f = tmp_path / "broken.py"
    f.write_text(BROKEN_FILE)
    res = run_cli("check-controller", f"{f}:Overdrive", "--json", tmp_path / "rep.json", timeout=120)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "thrust_within_limits" in res.stderr and "FAIL" in res.stdout
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["passed"] is False and "thrust_within_limits" in rep["failed_checks"]
    row = next(c for c in rep["checks"] if c["name"] == "thrust_within_limits")
    assert row["figure"] == pytest.approx(20.0, abs=1e-9)            # 40 N against a 20 N limit


@pytest.mark.parametrize("args, needle", [
    (["no_such_controller"], "unknown controller 'no_such_controller'"),
    (["/no/such/file.py:Ctrl"], "no such file"),
    (["pi", "--settings", '{"ts": 0.5'], "--settings: not valid JSON"),
    (["pi", "--settings", '{"gains": 1}'], "unknown field(s) ['gains']"),
    (["pi", "--settings", '{"ts": -1}'], "PISettings.ts"),
])
def test_cli_check_controller_bad_input_exits_2(args, needle):
    from typer.testing import CliRunner

    from testbed.cli import app

    res = CliRunner().invoke(app, ["check-controller", *args])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith("error: ") and needle in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and res.stdout == ""
