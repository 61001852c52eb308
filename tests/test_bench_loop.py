"""testbed bench loop reports what the loop costs beyond physics (structure, not speed)."""

import math

from testbed.bench import loop as bl


def test_bench_loop_keys_and_shares():
    res = bl.run(duration=3.0, cases=("S4", "formation4"))
    assert set(res["cases"]) == {"S4", "formation4"}
    for name, r in res["cases"].items():
        assert r["status"] == "ok"
        assert set(r["shares"]) == set(bl.PARTS)
        assert all(v >= 0 for v in r["shares"].values())
        # the parts are measured inside the loop's wall time and "other" is the remainder, so
        # the shares add up to 1 (to 2 %: the timers' own overhead)
        assert abs(sum(r["shares"].values()) - 1.0) < 0.02
        assert r["shares"]["physics"] > 0 and r["shares"]["planner"] > 0
        assert r["loop_over_physics"] > 0 and r["rtf"] > 0 and r["physics_rtf"] > 0
        assert abs(r["sim_time_s"] - 3.0) < 1e-6
    assert res["cases"]["formation4"]["vessels"] == 4


def test_bench_loop_repeats_take_the_least_of_each_side():
    """With repeats the figure is the least loop wall time over the least replay wall time;
    the spreads hold both, the median of the per-pair ratios lies within their bounds."""
    r = bl.run(duration=2.0, cases=("S4",), repeats=3)["cases"]["S4"]
    assert r["repeats"] == 3
    lo, hi = r["loop_wall_spread_s"]
    plo, phi = r["physics_wall_spread_s"]
    assert r["loop_wall_s"] == lo <= hi and r["physics_wall_s"] == plo <= phi
    assert math.isclose(r["loop_over_physics"], lo / plo)
    assert lo / phi - 1e-12 <= r["loop_over_physics_median"] <= hi / plo + 1e-12


def test_formation_scenario_is_valid_and_spaced():
    sc, _ = bl.formation_scenario(10, 5.0)
    assert len(sc.vessels) == 10 and sc.leader.name == "leader"
    pos = [(v.initial.x, v.initial.y) for v in sc.vessels]
    d = min(math.dist(a, b) for i, a in enumerate(pos) for b in pos[i + 1:])
    assert d >= 4.0           # m: no two start within the 1.5 m safety distance


def test_cli_bench_loop_bad_arguments_exit_2(tmp_path):
    from conftest import run_cli

    for args, needle in ((["--repeats", "0"], "--repeats 0"), (["--duration", "-1"], "--duration"),
                         (["--cases", ","], "--cases")):
        r = run_cli("bench", "loop", *args, "--json", tmp_path / "b.json")
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert needle in r.stderr + r.stdout
        assert not (tmp_path / "b.json").exists()
