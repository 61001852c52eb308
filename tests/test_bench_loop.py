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


def test_formation_scenario_is_valid_and_spaced():
    sc, _ = bl.formation_scenario(10, 5.0)
    assert len(sc.vessels) == 10 and sc.leader.name == "leader"
    pos = [(v.initial.x, v.initial.y) for v in sc.vessels]
    d = min(math.dist(a, b) for i, a in enumerate(pos) for b in pos[i + 1:])
    assert d >= 4.0           # m: no two start within the 1.5 m safety distance
