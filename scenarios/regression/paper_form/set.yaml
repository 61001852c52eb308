# The paper's form of the guidance, pinned: S1-S6 as in ../set.yaml, with the follower
# planner's eq. (14)-(16) as published (guidance.follower.spacing=time), the local
# planner's fallback chain as it was before issue 18 (guidance.local_planner.fallback=
# previous_slow) and the other vessels' predictions trusted as shared
# (guidance.agent.neighbour_margin=none) with no plan-consistency bound
# (guidance.local_planner.plan_consistency=0), with eq. (12)'s heading hold as it was
# before stop 25 (guidance.local_planner.heading_max_turn=pi/2, heading_min_step=0.02 m,
# heading_follow_reference=false).
# History of paper_form/baselines/:
# - issue 18: copies of ../baselines/S1-S6.json as committed before it (eaf8a0c; only their
#   "overrides" and "notes" edited). The paper's form reproduced them bit for bit, so the new
#   guidance left the paper's form unchanged.
# - issue 14: regenerated for S1, S3, S4, S6 (the PI position loop fix, FL-MPC's soft
#   predictive allocation); S2 and S5 (NMPC) are identical and were kept.
# - stop 25 (issue 18): the default heading hold changed (pi/4, 0.2 m); the old one was added
#   to the overrides above and the baselines kept.
# tests/test_formations.py runs it; by hand:
#   python -c "from testbed.regression.regress import regress; from pathlib import Path as P;
#   d = P('scenarios/regression/paper_form'); raise SystemExit(regress(set_file=d/'set.yaml',
#   baseline_dir=d/'baselines', out_dir=P('/tmp/paper_form')).exit_code)")
# Do not regenerate these baselines for a change of the default guidance: they are the paper's.
defaults:
  overrides: [timing.duration=60, timing.kpi_warmup=10, guidance.follower.spacing=time,
              guidance.local_planner.fallback=previous_slow, guidance.agent.neighbour_margin=none,
              guidance.local_planner.plan_consistency=0,
              guidance.local_planner.heading_max_turn=1.5707963267948966,
              guidance.local_planner.heading_min_step=0.02,
              guidance.local_planner.heading_follow_reference=false]
  position_tol_m: 0.5
entries:
  - {name: S1, scenario: S1}
  - {name: S2, scenario: S2}
  - {name: S3, scenario: S3, overrides: [timing.duration=40]}
  - {name: S4, scenario: S4}
  - {name: S5, scenario: S5}
  - {name: S6, scenario: S6}
