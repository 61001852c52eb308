"""MILP local planner, eq. (8)-(13) of method.md 2b, solved with HiGHS (highspy).

Decision: the planned positions p(k+i), i = 1..Np (p(k) = measured position, eq. 9).

Formulation (all polygons use unit normals n_m = [cos th_m, sin th_m], th_m = 2 pi m / K):

* Objective (8): sum_i w_i ||p~(k+i) - p(k+i)||, the norm linearised as a polygon norm
  ``objective_norm``: "l1" (|dx| + |dy|), "inf" (max(|dx|, |dy|)) or "octagon" (default,
  max_m n_m . d over 8 directions; within 8 % of the Euclidean norm). One epigraph
  variable e_i >= n_m . (p~_i - p_i) per step.
* Speed upper bound (11): n_m . (p_i - p_{i-1}) <= v_max ts cos(pi / K_v) for K_v =
  ``speed_sides`` directions: a polygon *inscribed* in the circle of radius v_max ts, so the
  true speed never exceeds v_max (the price: down to cos(pi/K_v) v_max between vertices,
  0.98 v_max for the default 16). Convex, no binaries.
* Speed lower bound (11): non-convex; with ``v_min`` > 0 it is a big-M disjunction over
  ``speed_lower_sides`` directions, n_m . (p_i - p_{i-1}) >= v_min ts - M (1 - c_im),
  sum_m c_im >= 1, M = (v_min + v_max) ts, which guarantees ||p_i - p_{i-1}|| >= v_min ts.
  Default v_min = 0 (relaxed): an open route ends in a stop, a follower must be able to
  wait for its leader, and the binaries cost time; the paper gives no value.
* Separation (10): for every other vessel j (its shared prediction at the same time index
  k+i) and every static point mass q (obstacles, canal walls), a big-M disjunction over
  K_s = ``separation_sides`` directions n_m . (p_i - q) >= d_safe - M_m (1 - b_m),
  sum_m b_m >= 1. Satisfying one half-plane implies ||p_i - q|| >= n_m . (p_i - q) >= d_safe,
  so the true Euclidean distance >= d_safe is *guaranteed* at every sample time (the
  excluded region is the polygon circumscribing the d_safe circle; conservative by at most
  1/cos(pi/K_s) = 8 % for the default 8 directions). Between samples the straight segment
  may cut a corner of the circle by at most (v_max ts)^2 / (8 d_safe) (~2 cm for the
  defaults); add it to d_safe if needed. The constraint at i = 0 is not imposed (the
  measured position is data).
* Speed by formulation: the reachable set of p_i is the disc D_i of radius R_i = i v_max ts
  around p(k) (it contains the inscribed speed polygons). For each (i, point, direction):
  max over D_i of n_m . (p - q) = n_m . (p0 - q) + R_i, min = n_m . (p0 - q) - R_i.
  - a pair (i, q) for which some direction holds over the whole disc is dropped (no
    binaries: it cannot conflict);
  - a direction that cannot hold anywhere in D_i is dropped (its binary is fixed to 0);
  - a pair with no possible direction left makes the problem infeasible without calling
    the solver;
  - big-M per row is the tight M_m = d_safe - min_{D_i} n_m . (p - q) (> 0);
  - variable bounds are the box around D_i, intersected with the corridor
    |p_i - p~_i|_inf <= ``max_deviation`` (widened per step when the vessel is far from the
    reference), which shrinks the reach and prunes most wall points;
  - lazy constraint generation (``lazy``): the MILP first holds only the pairs near the
    reference / warm-start plans; pairs the plan violates (true Euclidean distance) are
    added with their neighbourhood and the MILP re-solved, up to ``max_rounds`` (then the
    full model). The accepted plan satisfies every pair in the Euclidean sense;
  - obvious sides (``side_window``): where the warm-start plan that is valid for all pairs
    clears a point through direction m*, only m* +- side_window stay free (a restriction,
    so still safe; lifted again if it makes the MILP infeasible).
  Warm start: the shifted previous plan, the global reference rolled out under the speed
  limit and "stop here" are checked for feasibility in numpy; the best feasible one (with
  its binaries) is passed to HiGHS (setSolution).
* Margin and recovery: every pair keeps d = d_safe + ``margin`` (the controllers do not
  track the plan exactly; the KPIs check d_safe). A pair whose point is already closer to
  the measured position (d_now < d) needs only d_i = min(d, d_now - 0.02 + i v_recover ts)
  at step i, so the plan moves away instead of being infeasible.
* Budget (deterministic): threads = 1, random_seed 0, ``max_nodes`` B&B nodes per solve
  (HiGHS mip_max_nodes, optional mip_max_improving_sols), restarts / sub-MIP heuristics /
  strong branching off (``_MIP_OPTIONS``), at most ``max_rounds`` lazy rounds + one full
  round, and at most one side-restriction lift. When the node limit binds, the best
  incumbent is used (status "work_limit"; a lazy round whose incumbent violates a pair adds
  it and goes on). The same inputs give bit-identical plans on any machine. ``time_limit``
  (wall clock, total per plan, default 10 s) is only a safety net that a normal run never
  reaches; reaching it (status "wallclock limit ...", counted in the module's
  ``wallclock_hits``) returns the valid warm-start plan or the fallback and makes the result
  machine dependent. A fresh HiGHS instance is made per solve (0.05 ms).
* Recovery chain when the MILP has no solution, ``fallback = "brake"`` (default): every exit
  keeps the vessels apart, each with a stated guarantee (below, "Fallback guarantees").
  The legacy chain (``fallback`` "previous_slow", "hold" or "global_clipped", the planner
  as it was before): (1) re-solve "relaxed" (keep at least the current clearance, no
  growth; corridor ``recover_deviation``; fallback name "relaxed", not a failure); (2) the
  ``fallback`` setting below; (3) after more than ``escalate_after`` consecutive failures, a
  plan that makes progress: the relaxed MILP with the other vessels only ("vessels_only",
  static points ignored), else the clipped global reference (everything ignored).
* Heading (12): psi_d(k+i) = atan2(dy, dx) of consecutive planned positions, i >= 1;
  when the step is shorter than ``heading_min_step`` the previous heading is held (seeded
  by the global reference heading psi~(k)); psi_d(k) = psi_d(k+1); the sequence is unwrapped.

Failure never raises. Without an incumbent (infeasible, time limit, solver error) the
``fallback`` setting decides: "previous_slow" (default: the previous plan shifted one step,
re-anchored at the measured position, its steps scaled by ``fallback_speed_factor``; "hold"
when there is no previous plan or when that plan comes closer than d_safe to a point mass
or a vessel prediction), "hold" (stay at the measured position) or "global_clipped"
(the global reference rolled out under the speed limit, ignoring obstacles). The Diagnostics
report status, fallback name and failed = True.

Fallback guarantees (``fallback = "brake"``). Notation: D = d_safe_vessel for another
vessel's shared prediction (in the MILP exits plus that vessel's extra margin, ``plan``'s
other_margins: the agent's measured neighbour margin), d_safe_obstacle + radius for a static point; d_now = the
distance of that pair at the measured position ("d_now - 0.02" below is max(d_now - 0.02,
0.05), as in the MILP's recovery rows); "pair" = (step i >= 1, vessel prediction at step i
or static point). Every exit can be checked against every pair in Euclidean distance in
numpy (``LocalPlanner.last_check``: the braking exits are checked as they are made, the
MILP exits on first access, since their lazy rounds already verified every pair), and
``Diagnostics.status`` says which exit ran, why the ones before it did not, and (braking
exits) the smallest clearance the plan keeps.

=============  ==============================================================================
exit           guarantee at every planned step, to every pair
=============  ==============================================================================
MILP           distance >= min(D + margin, d_now - 0.02 + i v_recover ts)  (fallback None)
"warm_start"   the same (a warm-start candidate meeting every constraint, when the solver
               stops without an incumbent)
"relaxed"      distance >= min(D + margin, d_now - 0.02): never closer than now
"wide"         as "relaxed", corridor ``wide_deviation``; taken instead of "relaxed" after more
               than ``escalate_after`` consecutive failures, so a vessel boxed in by its
               corridor moves on (it replaces "vessels_only", which ignored static points)
"brake"        distance >= min(D, d_now - 0.02): the best of the braking plans (decelerate
               at ``brake_decel`` to rest along the current velocity, along the previous plan,
               or stand still), each stopping inside the horizon; a vessel at rest is what
               the others' planners see in its shared prediction, so they give way to it
               (priority: a vessel that brakes or holds has right of way)
"evade"        taken when every braking plan would come closer than min(D, d_now - 0.02)
               (another vessel's *prediction* runs into it): the plan, among the braking plans
               and moves away in ``evade_directions`` directions at ``evade_speed``, that keeps
               the bound to every static point (or, if none can, intrudes least) and, among
               those, has the smallest worst intrusion max(min(D, d_now - 0.02) - distance)
               into the vessel pairs. When that is <= 0
               it keeps the "brake" bound; otherwise no plan of the set can, the status says
               "guarantee NOT kept" with the clearance, and the plan is still never worse than
               braking (the name stays "brake" if a braking plan is the least bad)
=============  ==============================================================================

``points_from_polyline`` / ``points_from_polygon`` turn canal walls and large objects into
point masses at a spacing (default 1.0 m). With spacing s and safety distance d the
clearance kept from the wall between two points is sqrt(d^2 - (s/2)^2); s <= d keeps at
least 0.87 d. Polygons are represented by their boundary points only; with s <= d the
excluded discs overlap, so a plan cannot step through the boundary at a sample time.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time

import numpy as np

from controllers.guidance import planner_kernels
from controllers.guidance._util import check_bool, check_choice, coerce_float, coerce_int, unwrap_near
from controllers.protocol import Diagnostics

try:  # highspy is a hard dependency of the project; import lazily-safe anyway
    import highspy
    from highspy import _core as _highs_core
except Exception:  # pragma: no cover
    highspy = None
    _highs_core = None

_BANNER_DONE = False


def _new_highs():
    """A bare HiGHS instance (the core class: no Python callback objects, ~0.05 ms).

    HiGHS prints its banner ("Running HiGHS ... Copyright") to the C-level stdout when the
    first instance of the process is constructed, before any option can be set; that first
    construction runs with file descriptor 1 redirected to /dev/null."""
    global _BANNER_DONE
    cls = getattr(_highs_core, "_Highs", None) or highspy.Highs
    if _BANNER_DONE:
        return cls()
    import os
    import sys

    try:
        sys.stdout.flush()
    except Exception:  # pragma: no cover
        pass
    saved = None
    try:
        saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except OSError:  # pragma: no cover - no usable fd 1
        saved = None
    try:
        h = cls()
    finally:
        if saved is not None:
            os.dup2(saved, 1)
            os.close(saved)
        _BANNER_DONE = True
    return h


_MIP_OPTIONS = {"mip_allow_restart": False, "mip_heuristic_effort": 0.0,
                "mip_heuristic_run_rins": False, "mip_heuristic_run_rens": False,
                "mip_heuristic_run_root_reduced_cost": False,
                "mip_heuristic_run_feasibility_jump": False, "mip_pscost_minreliable": 0}
"""HiGHS options of every local-planner solve (see ``LocalPlanner._highs``)."""

wallclock_hits = 0
"""Process-wide count of plans that reached the wall-clock safety net ``time_limit``."""


@dataclasses.dataclass(frozen=True)
class LocalPlannerSettings:
    """Settings of the MILP local planner."""

    d_safe_vessel: float = 1.5
    """Safety distance to other vessels' predicted positions, m (> 0)."""
    d_safe_obstacle: float = 1.5
    """Safety distance to static point masses (obstacles, walls), m (> 0)."""
    v_max: float = 1.5
    """Upper speed bound of eq. (11), m/s (> 0)."""
    v_min: float = 0.0
    """Lower speed bound of eq. (11), m/s in [0, v_max); 0 = relaxed (no binaries)."""
    objective_norm: str = "octagon"
    """Linearised norm of eq. (8): "l1", "inf" or "octagon"."""
    separation_sides: int = 4
    """Directions of the separation disjunction (polygon circumscribing d_safe), in [4, 32].
    4 (a square, up to sqrt(2) conservative on its diagonals) is the default by measurement:
    on the hard steps of S3 (a follower between the leader and the object) 8 directions took
    150-270 ms per plan and 4 took 15-40 ms, with the margin keeping d_safe in closed loop."""
    separation_frame: str = "axes"
    """Orientation of the separation polygon: "axes" (the same K directions for every pair,
    the first along north) or "bearing" (an extension: for the pairs with another vessel, the
    first direction is the bearing from its predicted position to the measured position, so
    the side this vessel is on is a face of the polygon, not a corner; static points keep
    "axes")."""
    speed_sides: int = 16
    """Sides of the speed polygon inscribed in the v_max circle, in [4, 64]."""
    speed_lower_sides: int = 8
    """Directions of the v_min disjunction, in [4, 32] (used only when v_min > 0)."""
    margin: float = 0.4
    """Planning margin, m (>= 0): the MILP keeps d_safe + margin from points and vessels, so
    the real vessels (which do not track their plans exactly) keep d_safe; the KPIs check d_safe."""
    v_recover: float = 0.5
    """Recovery, m/s (>= 0): when the measured position is already closer than d_safe + margin
    to a point or vessel (distance d_now), step i of that pair only needs
    min(d_safe + margin, d_now + i v_recover ts), so the plan moves away instead of being
    infeasible."""
    max_nodes: int = 30
    """Deterministic work limit: HiGHS mip_max_nodes per MILP solve (per lazy round), in
    [1, 10^6]. When it binds the best incumbent is used (status "work_limit")."""
    max_improving_sols: int = 0
    """Deterministic work limit: HiGHS mip_max_improving_sols per solve (0 = no limit)."""
    time_limit: float = 10.0
    """Wall-clock safety net per plan, s (> 0); a normal run never reaches it (the work limits
    bind first). Reaching it makes the result machine dependent; counted in
    ``LocalPlanner.wallclock_hits`` and status "wallclock limit ...". 10 s: with 1 s (the value
    before), 5 of 191 ten-vessel campaign runs on the 2-core VM, with four processes sharing
    it, had a plan of 0.9-1.05 s (the node limits of up to eight solves: lazy rounds, the
    full model, the relaxed and wide re-solves); three of them went past 1 s, and there the
    result depended on the machine's load."""
    escalate_after: int = 2
    """Consecutive plans without a MILP solution after which the fallback escalates to a plan
    that makes progress (the MILP with the other vessels only, then the clipped global
    reference), in [1, 1000]."""
    recover_deviation: float = 8.0
    """Corridor half-width (m, > 0) of the relaxed re-solve made when the MILP fails."""
    mip_rel_gap: float = 0.02
    """Relative MIP gap at which HiGHS stops, in [0, 1)."""
    mip_abs_gap: float = 0.05
    """Absolute MIP gap at which HiGHS stops, m of summed tracking error (>= 0)."""
    warm_start: bool = True
    """Pass the best feasible of (shifted previous plan, clipped global reference) to HiGHS."""
    heading_min_step: float = 0.2
    """Planned steps shorter than this hold the previous heading, m (>= 0). Default 0.2 m (0.4 m/s
    at ts = 0.5 s; the paper's route speed is 0.5 m/s, 0.25 m a step): a slow step's direction
    says little about where the hull should point, and turning the hull toward it excites the
    heading loop. 0.02 m (the value until stop 25) took the direction of 0.1 m detours as
    heading references (S3 at 65 s: a 1.4 rad pulse for one period, after which the FL-MPC
    leader swung +-0.8 rad for 10 s on the design model itself); see ``heading_max_turn`` for
    what the two changed, measured together."""
    heading_max_turn: float = 0.7853981633974483
    """Planned steps whose direction turns by more than this (rad, in (0, pi]) from the
    heading held so far keep that heading in eq. (12): the vessel (fully actuated) backs or
    crabs along it instead of turning round for one sample. pi = eq. (12) exactly. A turn made
    in steps of at most this each is followed step by step (the held heading moves with each
    accepted step), and the held heading starts each plan at the global reference's
    psi~(k), so route corners turn the hull when the reference does.

    Default pi/4 (with ``heading_min_step`` 0.2 m; until stop 25: pi/2 and 0.02 m). The square
    separation polygon gives axis-aligned detours, and their 90 deg kinks became heading
    references that turned the hull by 90 deg for one or two periods. With the thrusters' lag
    of the field plant (``plant.thrusters``) the FL-MPC's heading loop then rang: S3 seed 1,
    field plant, yaw rate up to 4 rad/s, follower1 spinning three turns past the moored boat
    and touching it (83.8 s). Measured with ``testbed run`` and the
    ``guidance.local_planner.heading_max_turn`` / ``heading_min_step`` overrides (README,
    "Heading references from the plan"):

    * design model, S3: mean |r| over all vessels 0.36 -> 0.08 rad/s, p99 2.65 -> 1.34 rad/s;
    * field plant, S3, S6, E3, fault_gnss_dropout, fault_thruster x seeds 1-4, 120 s: runs with
      a contact 4 / 20 (one hull-hull) -> 1 / 20 (fault_gnss_dropout seed 2, dead reckoning in
      the dropout); mean |r| 0.77 -> 0.50 rad/s;
    * field plant, FL-MPC and NMPC scenarios x seeds 0-3: heading RMSE and thrust effort lower
      in each (S3 0.92 -> 0.54 rad, 215 -> 176), table in the README;
    * with ideal thrusters the field plant's mean |r| halves again (0.74 -> 0.35 rad/s, S3
      seed 1): the remaining heading activity is the FL-MPC against the thrusters' lag, a
      model mismatch of the paper's controller, not of the guidance;
    * the price is sway: a crabbed sideways move needs the sway thrust the Roboat has less
      of. The nominal seed-0 campaign: 199 / 200 runs without a hull-hull contact (200 / 200
      before); campaign_0156 (five vessels mirroring their offsets) touches, 2 contacts at
      0.91 m. Following a large turn when the next step continues it cleared that variant but
      gave 197 / 200 over the campaign, so it was not kept.

    Earlier (pi -> pi/2, ``testbed bench controllers``, NMPC followers passing the object): the
    back-and-forth steps' pi jumps spun the followers at the 1 rad/s bound for ~20 s; with pi/2
    the samples at |r| > 0.9 rad/s fell from 95 to 38 of 600."""
    heading_follow_reference: bool = True
    """A planned step within ``heading_max_turn`` of the global reference's heading at its row
    sets the heading even when it turns more than that from the heading held so far (a route
    corner the plan follows is turned where the plan turns, not one period late). False: the
    hold as before stop 25 (compared with the held heading only)."""
    fallback: str = "brake"
    """Without a feasible plan: "brake" (the safe chain, "Fallback guarantees" in the module
    docstring), or the legacy chain with "previous_slow", "hold" or "global_clipped"."""
    fallback_speed_factor: float = 0.5
    """"previous_slow": scale of the previous plan's steps, in [0, 1]."""
    brake_decel: float = 0.5
    """"brake": deceleration of the braking plans, m/s^2 (> 0); the 1:4 Roboat brakes at up
    to ~3 m/s^2 (2 x 20 N on 13 kg), so the controllers can follow it."""
    evade_speed: float = 0.5
    """"evade": speed of the moves away, m/s (> 0, <= v_max)."""
    evade_directions: int = 8
    """"evade": number of directions tried, in [4, 64]."""
    wide_deviation: float = 20.0
    """"wide": corridor half-width (m, > 0) of the MILP re-solve after repeated failures."""
    threads: int = 1
    """HiGHS threads, in [1, 64]."""
    terminal_weight: float = 1.0
    """Weight of the last step's tracking error relative to the others (>= 0)."""
    smoothing_weight: float = 0.0
    """Weight (>= 0; 0 = eq. 8 exactly, the default) of an added term
    sum_i ||p(k+i+1) - 2 p(k+i) + p(k+i-1)|| (same polygon norm, i = 1..Np-1, p(k) the
    measured position). Eq. (8) alone is degenerate around an object: many plans cost the
    same and the LP vertex HiGHS returns can zig-zag (seen in ``testbed bench controllers``:
    consecutive planned steps turning by up to pi). A small weight (0.2) picks the smooth
    plan among near-equal ones; the reversing-step hold of ``heading_max_turn`` already
    removes the worst effect of the zig-zags on the heading reference, so it is off by
    default to keep eq. (8) as published."""
    lazy: bool = True
    """Lazy constraint generation: start with the separation pairs near the reference and the
    warm-start plans, add the pairs the plan violates (Euclidean) and re-solve. The result
    satisfies every pair. False: all pairs at once."""
    max_rounds: int = 6
    """Lazy rounds before the full model is solved, in [1, 50]."""
    active_margin: float = 0.5
    """Lazy: pairs closer than d_safe / cos(pi/K) + this to a trial plan are activated, m (>= 0)."""
    side_window: int = 1
    """Obvious sides: where the shifted previous plan (or the clipped reference) clears a
    point through direction m*, only directions within +-side_window of m* stay free
    (-1 = all directions, exact). A restriction, so safety is kept; in [-1, 16]."""
    plan_consistency: float = 0.5
    """Consistency with the shared plan, m (>= 0; 0 = off, the paper's form), an extension for
    planners that re-plan at the same instant against each other's shared plans (two of them
    can otherwise both move into the space the other's old plan left: campaign_0156). Used
    with ``plan``'s other_priority (``controllers.agent`` asks the guidance's ``priority_over``:
    a leader has right of way over its followers, the follower yield rule orders two
    followers, fleet priority orders fleets). In the MILP's normal mode, while a vessel that
    yields to this one (or one without an order) is within reach, rows 1..N-1 stay within this
    (Euclidean: a box of half-width / sqrt(2) per axis, plus the vessel's current deviation
    from its previous plan) of where the previous plan put them; and the MILP keeps this much
    more from every vessel this one yields to (or without an order). So the vessel with right
    of way is predictable and the one that yields keeps room for what it may still do: two
    plans made at the same instant keep d_safe + margin from each other
    (tests/test_formation_safety.py). When the bound leaves the MILP without a plan it is
    lifted and the MILP solved again before the recovery chain ("consistency lifted"), keeping
    this much more from every vessel, those that yield included: the lifted plan may move as
    freely as theirs, so it keeps the room they were promised (with the lift keeping only
    d_safe + margin from them, campaign_0016, 9 vessels changing to two columns, had 60
    contacts; with the extra, none, 1.78 m). The relaxed and wide re-solves and the braking
    exits do without it. The default 0.5 is by
    measurement (README, "Formations at scale"), together with the agent's
    ``priority_error_limit`` (1.0 m), which stops a vessel from being held for one that cannot
    keep to its predictions (fault_thruster, tests/test_fidelity.py: without it the healthy
    follower is held to its plan while the one with the dead thruster drifts into it). The
    paper's form (scenarios/regression/paper_form) pins 0."""
    max_deviation: float = 4.0
    """Corridor: |p(k+i) - p~(k+i)| <= this per axis (inf-norm), m (> 0); widened per step
    to keep the measured position's reach nonempty. Bounds the reachable set for pruning."""

    def __post_init__(self) -> None:
        coerce_float(self, "d_safe_vessel", 0.0, None, lo_open=True)
        coerce_float(self, "d_safe_obstacle", 0.0, None, lo_open=True)
        coerce_float(self, "v_max", 0.0, None, lo_open=True)
        coerce_float(self, "v_min", 0.0, self.v_max, hi_open=True)
        check_choice(self, "objective_norm", ("l1", "inf", "octagon"))
        coerce_int(self, "separation_sides", 4, 32)
        check_choice(self, "separation_frame", ("axes", "bearing"))
        coerce_int(self, "speed_sides", 4, 64)
        coerce_int(self, "speed_lower_sides", 4, 32)
        coerce_float(self, "time_limit", 0.0, None, lo_open=True)
        coerce_float(self, "margin", 0.0)
        coerce_float(self, "v_recover", 0.0)
        coerce_int(self, "max_nodes", 1, 1_000_000)
        coerce_int(self, "max_improving_sols", 0, 1_000_000)
        coerce_int(self, "escalate_after", 1, 1000)
        coerce_float(self, "recover_deviation", 0.0, None, lo_open=True)
        coerce_float(self, "mip_rel_gap", 0.0, 1.0, hi_open=True)
        coerce_float(self, "mip_abs_gap", 0.0)
        check_bool(self, "warm_start")
        coerce_float(self, "heading_min_step", 0.0)
        check_bool(self, "heading_follow_reference")
        coerce_float(self, "heading_max_turn", 0.0, math.pi, lo_open=True)
        check_choice(self, "fallback", ("brake", "previous_slow", "hold", "global_clipped"))
        coerce_float(self, "brake_decel", 0.0, None, lo_open=True)
        coerce_float(self, "evade_speed", 0.0, self.v_max, lo_open=True)
        coerce_int(self, "evade_directions", 4, 64)
        coerce_float(self, "wide_deviation", 0.0, None, lo_open=True)
        coerce_float(self, "fallback_speed_factor", 0.0, 1.0)
        coerce_int(self, "threads", 1, 64)
        coerce_float(self, "terminal_weight", 0.0)
        coerce_float(self, "smoothing_weight", 0.0)
        coerce_float(self, "max_deviation", 0.0, None, lo_open=True)
        coerce_float(self, "plan_consistency", 0.0, 100.0)
        check_bool(self, "lazy")
        coerce_int(self, "max_rounds", 1, 50)
        coerce_int(self, "side_window", -1, 16)
        coerce_float(self, "active_margin", 0.0)


@dataclasses.dataclass
class LocalPlan:
    """Output of the local planner."""

    positions: np.ndarray
    """Planned positions p(k+i), i = 0..Np, (Np+1, 2), m; row 0 = measured position."""
    eta_d: np.ndarray
    """Reference eta_d(k+i) = [x_d, y_d, psi_d] of eq. (13), (Np+1, 3)."""
    diagnostics: Diagnostics
    """status: "optimal", "work_limit" (best incumbent), "infeasible", "relaxed (...)" etc."""
    n_binaries: int = 0
    """Number of binary variables in the MILP after pruning."""
    n_pairs: int = 0
    """Number of (step, point) separation pairs kept after pruning."""


# --- point masses from shapes ------------------------------------------------------------------

def points_from_polyline(vertices, spacing: float = 1.0) -> np.ndarray:
    """Point masses along a polyline (a canal wall): every vertex plus points at most
    ``spacing`` m apart along each segment (evenly spread). Returns (P, 2)."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if spacing <= 0:
        raise ValueError(f"spacing = {spacing!r}: must be > 0")
    if len(v) == 1:
        return v.copy()
    out = [v[:1]]
    for a, b in zip(v[:-1], v[1:]):
        L = float(np.linalg.norm(b - a))
        n = max(int(math.ceil(L / spacing - 1e-9)), 1)
        f = np.arange(1, n + 1)[:, None] / n
        out.append(a + f * (b - a))
    return np.vstack(out)


def points_from_polygon(vertices, spacing: float = 1.0) -> np.ndarray:
    """Point masses on the boundary of a closed polygon (a large object), spacing as above."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    if len(v) >= 2 and np.linalg.norm(v[0] - v[-1]) > 1e-9:
        v = np.vstack([v, v[:1]])
    return points_from_polyline(v, spacing)[:-1] if len(v) > 2 else v.copy()


def point_masses(walls=(), obstacles=(), points=(), spacing: float = 1.0) -> np.ndarray:
    """All static point masses: walls (polylines), obstacles (polygons), extra single points."""
    parts = [points_from_polyline(w, spacing) for w in walls]
    parts += [points_from_polygon(o, spacing) for o in obstacles]
    if len(points):
        parts.append(np.asarray(points, dtype=float).reshape(-1, 2))
    return np.vstack(parts) if parts else np.zeros((0, 2))


def _split_points(static_points) -> tuple[np.ndarray, np.ndarray]:
    """(P, 2) centres and (P,) radii of static point masses given as (P, 2) (radius 0) or
    (P, 3) [x, y, radius]: a circular obstacle is one point with its radius, exactly."""
    P = np.asarray(static_points, dtype=float)
    if P.ndim == 2 and P.shape[1] == 3:
        return P[:, :2], P[:, 2]
    P = P.reshape(-1, 2)
    return P, np.zeros(len(P))


@functools.lru_cache(maxsize=64)
def _dirs(k: int, offset: float = 0.0) -> np.ndarray:
    """K unit directions [cos th_m, sin th_m], th_m = offset + 2 pi m / K (read-only, cached)."""
    th = offset + 2 * np.pi * np.arange(k) / k
    d = np.column_stack([np.cos(th), np.sin(th)])
    d[np.abs(d) < 1e-12] = 0.0
    d.flags.writeable = False
    return d


def _norm_dirs(name: str) -> np.ndarray:
    if name == "l1":
        return np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])
    if name == "inf":
        return np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    return _dirs(8)


def _project(a: np.ndarray, S: np.ndarray) -> np.ndarray:
    """n_m . a per pair and direction: a (pairs, 2) or (2,), S (K, 2) shared or (pairs, K, 2)."""
    if S.ndim == 2:
        return a @ S.T if a.ndim == 2 else (a @ S.T)[None, :]
    if a.ndim == 1:
        return S[:, :, 0] * a[0] + S[:, :, 1] * a[1]
    return S[:, :, 0] * a[:, 0:1] + S[:, :, 1] * a[:, 1:2]


def _second_diff_norm(pos: np.ndarray, ND: np.ndarray) -> np.ndarray:
    """Polygon norm of p_{i+1} - 2 p_i + p_{i-1}, i = 1..N-1 (pos rows 0..N, row 0 measured)."""
    d2 = pos[2:] - 2 * pos[1:-1] + pos[:-2]
    return np.max(d2 @ ND.T, axis=1)


def headings_from_positions(pos: np.ndarray, psi_seed: float, min_step: float,
                            max_turn: float = math.pi, ref_psi=None) -> np.ndarray:
    """Eq. (12) with the tiny-step hold and the reversing-step hold; psi(0) = psi(1);
    unwrapped near psi_seed. A step whose direction turns by more than max_turn from the
    heading held so far keeps that heading (the vessel backs or crabs along it), unless it is
    within max_turn of the global reference's heading at its row (``ref_psi``, (n,), optional):
    a route corner the plan follows is turned where the plan turns."""
    n = len(pos)
    psi = np.empty(n)
    prev = psi_seed
    d = np.diff(pos, axis=0)
    for i in range(1, n):
        if math.hypot(d[i - 1, 0], d[i - 1, 1]) > max(min_step, 1e-9):
            cand = math.atan2(d[i - 1, 1], d[i - 1, 0])
            if (abs(math.remainder(cand - prev, 2 * math.pi)) <= max_turn + 1e-12
                    or (ref_psi is not None
                        and abs(math.remainder(cand - ref_psi[i], 2 * math.pi)) <= max_turn + 1e-12)):
                prev = cand
        psi[i] = prev
    psi[0] = psi[1] if n > 1 else psi_seed
    if n > 2:
        # the first segment starts at the measured position (eq. 9): its direction carries
        # the tracking error and would feed it back as a heading command (measured: FL-MPC
        # followers oscillated with 0.55 rad heading RMSE on a plan equal to the global
        # reference); rows 0 and 1 take the heading of the first planned segment instead
        psi[0] = psi[1] = psi[2]
    return unwrap_near(psi, psi_seed)


class LocalPlanner:
    """Collision-free local reference by the MILP of eq. (8)-(12) (module docstring)."""

    def __init__(self, settings: LocalPlannerSettings | None = None) -> None:
        self.settings = settings or LocalPlannerSettings()
        planner_kernels.warm_up()       # compiled once per process, not inside a control period
        self._prev: np.ndarray | None = None
        self._extra = np.zeros(0)
        """Extra separation per entry of the current plan's ``others`` (``plan``), m."""
        self._vessels_near = False
        """Whether the current plan's ``plan_consistency`` bound applies (``_boxes``)."""
        self._ref_psi: np.ndarray | None = None
        """The current plan's global reference headings for eq. (12)'s hold (``_finish``), or
        None (``heading_follow_reference`` off, or a reference without finite headings)."""
        self._h = None
        self._last_check = None
        self._check_args = None
        self.extra_options: dict = {}
        """Extra HiGHS options (name -> value), applied when the solver is created."""
        self.last_timing: dict = {}
        self._streak = 0
        """Consecutive plans without a MILP solution (drives the escalation)."""
        self.counters: dict = {}
        """Counts per outcome (status / fallback name) since construction."""

    @property
    def last_check(self) -> dict | None:
        """``check_plan`` of the last plan against every pair (None before the first plan)."""
        if self._last_check is None and self._check_args is not None:
            pos, p0, others, static_points, margin, ts, grow = self._check_args
            self._last_check = self.check_plan(pos, p0, others, static_points, margin=margin, ts=ts, grow=grow)
            self._check_args = None
        return self._last_check

    @last_check.setter
    def last_check(self, value: dict | None) -> None:
        self._last_check = value
        self._check_args = None

    def reset(self) -> None:
        self._prev = None
        self._streak = 0
        self._extra = np.zeros(0)
        self._vessels_near = False

    def _highs(self):
        if self._h is None:
            st = self.settings
            h = _new_highs()
            h.setOptionValue("output_flag", False)
            h.setOptionValue("log_to_console", False)
            h.setOptionValue("threads", st.threads)
            h.setOptionValue("random_seed", 0)
            h.setOptionValue("mip_rel_gap", st.mip_rel_gap)
            h.setOptionValue("mip_abs_gap", st.mip_abs_gap)
            h.setOptionValue("mip_max_nodes", st.max_nodes)
            # a small MILP solved under a node budget: HiGHS's restarts, sub-MIP heuristics
            # (RINS/RENS, feasibility jump) and strong branching cost more than they gain
            # here (measured on the S1-S6 instances); the warm start provides the incumbent
            for k, v in _MIP_OPTIONS.items():
                h.setOptionValue(k, v)
            if st.max_improving_sols > 0:
                h.setOptionValue("mip_max_improving_sols", st.max_improving_sols)
            for k, v in self.extra_options.items():
                h.setOptionValue(k, v)
            self._h = h
        return self._h

    # --- public ---------------------------------------------------------------------------
    def plan(self, p0, global_ref: np.ndarray, ts: float, others=(), static_points=None,
             v0=None, other_margins=None, other_priority=None) -> LocalPlan:
        """Plan p(k..k+Np).

        p0: measured position (2,) (or a pose; only x, y are used).
        global_ref: p~(k+i), i = 0..Np, (Np+1, 2 or 3) (psi column used to seed the heading).
        others: other vessels' predicted positions on this planner's time grid, each
            (Np+1, 2) (row i at t + i ts; shorter arrays hold their last row).
        static_points: (P, 2) point masses (obstacles, walls).
        v0: the vessel's velocity [dx/dt, dy/dt] (NED, m/s), used by the braking fallback
            (None: taken from the previous plan's first step).
        other_margins: extra separation per entry of ``others``, m (>= 0; None = 0): how far
            that vessel's shared prediction is trusted (``controllers.agent``: its measured
            prediction error). The MILP's rows of that vessel (every mode: normal, relaxed,
            wide, and the warm start) keep d_safe_vessel + margin + extra. The braking exits
            ("brake", "evade") keep their bound with D = d_safe_vessel: they are the last
            resort, and a bound raised by the extra made them evade (move at evade_speed)
            where braking would have done; measured on the campaign's formation changes (seed
            0): with the extra in every exit 3 of the first 169 variants touched, with it in
            the MILP only none of those 3 nor of the 6 that touched without it.
        other_priority: per entry of ``others``, +1 when this vessel has right of way over it
            (it yields to this one), -1 when this vessel yields to it, 0 (or None for all)
            when no rule orders the pair. Used only with ``plan_consistency`` c > 0 (settings):
            this plan is held within c of the previous one while a vessel of priority >= 0 is
            within reach (``_boxes``), and the MILP keeps c more from every vessel of priority
            <= 0 (it may move by c since it shared its plan). The vessel with right of way is
            predictable, the one that yields plans around it with room for that: two plans made
            at the same instant against each other's shared plans then keep d_safe + margin
            from each other (plus the current tracking errors, which the neighbour margin
            carries).
        """
        t0 = time.perf_counter()
        self.last_timing = {}
        self.last_check = None
        st = self.settings
        n_o = len(others)
        extra = np.zeros(n_o) if other_margins is None else np.asarray(other_margins, dtype=float).reshape(-1)
        if extra.shape != (n_o,) or not np.isfinite(extra).all() or np.any(extra < 0):
            raise ValueError(f"other_margins: {n_o} finite values >= 0 expected, got {other_margins!r}")
        prio = np.zeros(n_o, dtype=int) if other_priority is None else \
            np.sign(np.asarray(other_priority, dtype=float).reshape(-1)).astype(int)
        if prio.shape != (n_o,):
            raise ValueError(f"other_priority: {n_o} values in (-1, 0, 1) expected, got {other_priority!r}")
        if st.plan_consistency > 0:
            extra = extra + st.plan_consistency * (prio <= 0)
        self._extra = extra
        self._vessels_near = st.plan_consistency > 0 and self._vessel_within_reach(
            p0, len(global_ref) - 1, ts, others, prio >= 0)
        ref = np.asarray(global_ref, dtype=float)
        N = len(ref) - 1
        p0 = np.asarray(p0, dtype=float)[:2]
        psi_seed = float(ref[0, 2]) if ref.shape[1] > 2 else 0.0
        self._ref_psi = ref[:, 2] if (st.heading_follow_reference and ref.shape[1] > 2
                                      and np.isfinite(ref[:, 2]).all()) else None
        if N < 1:
            pos = p0[None, :].copy()
            return self._finish(pos, psi_seed, Diagnostics(status="empty_horizon"), t0, 0, 0)
        finite = bool(np.isfinite(ref).all() and np.isfinite(p0).all())
        self._t_plan = t0
        try:
            if not finite:
                raise ValueError("non-finite measured position or global reference")
            pos, diag, nb, npairs = self._solve(p0, ref[:, :2], ts, others, static_points)
            if pos is None and self._vessels_near and not diag.status.startswith("wallclock"):
                # the consistency bound (held for a vessel that yields) left no plan, e.g. one
                # that keeps the extra distance from a vessel with right of way: lifted, the
                # normal MILP again before the recovery chain, now keeping c more from the
                # vessels that yield as well (the lifted plan is no longer held, so they cannot
                # count on it staying within c of what it shared)
                self._vessels_near = False
                self._extra = extra + st.plan_consistency * (prio > 0)
                try:
                    pos, diag, nb, npairs = self._solve(p0, ref[:, :2], ts, others, static_points)
                finally:
                    self._extra = extra       # the recovery chain keeps the usual distances
                if pos is not None:
                    diag.status = f"{diag.status} (consistency lifted)"
        except Exception as exc:  # never raise to the caller
            pos, diag, nb, npairs = None, Diagnostics(status=f"error: {exc!r}", failed=True), 0, 0
        if st.fallback == "brake":
            return self._plan_safe(p0, ref, ts, others, static_points, v0, t0, psi_seed, finite,
                                   pos, diag, nb, npairs)
        if pos is None and finite and not diag.status.startswith("wallclock"):
            # recovery 1: keep at least the current clearance, wider corridor (no growth)
            try:
                pos2, diag2, nb2, np2 = self._solve(p0, ref[:, :2], ts, others, static_points, mode="relaxed")
            except Exception:  # pragma: no cover
                pos2 = None
            if pos2 is not None:
                pos, nb, npairs = pos2, nb2, np2
                diag = Diagnostics(status=f"relaxed ({diag.status})", iterations=diag2.iterations,
                                   fallback="relaxed")
        if pos is None:
            self._streak += 1
            if not np.isfinite(ref).all():
                ref = np.tile(np.r_[p0, psi_seed if math.isfinite(psi_seed) else 0.0], (N + 1, 1))
                psi_seed = float(ref[0, 2])
            name = None
            if finite and self._streak > self.settings.escalate_after:
                # escalation: the fallback has been taken several times in a row; make progress
                # with the other vessels' separation only (static points are ignored)
                try:
                    pos3, diag3, _, _ = self._solve(p0, ref[:, :2], ts, others, None, mode="relaxed")
                except Exception:  # pragma: no cover
                    pos3 = None
                if pos3 is not None:
                    pos, name = pos3, "vessels_only"
                else:
                    pos, name = self._clipped_rollout(p0, ref[:, :2], ts, self.settings.v_max * ts), \
                        "global_clipped"
            if pos is None:
                pos, name = self._fallback(p0, ref[:, :2], ts, others, static_points)
            diag.fallback = name
            diag.failed = True
        else:
            self._streak = 0
        key = diag.fallback or diag.status
        self.counters[key] = self.counters.get(key, 0) + 1
        return self._finish(pos, psi_seed, diag, t0, nb, npairs)

    # --- the safe chain (fallback = "brake"; module docstring, "Fallback guarantees") ----------
    def _plan_safe(self, p0, ref, ts, others, static_points, v0, t0, psi_seed, finite, pos, diag, nb, npairs):
        st = self.settings
        N = len(ref) - 1
        why = []
        if pos is None:
            why.append(f"MILP {diag.status}")
            modes = ["relaxed"] + (["wide"] if self._streak >= st.escalate_after else [])
            if finite and not diag.status.startswith("wallclock"):
                for mode in modes:
                    try:
                        pos2, diag2, nb2, np2 = self._solve(p0, ref[:, :2], ts, others, static_points, mode=mode)
                    except Exception as exc:  # pragma: no cover
                        pos2, diag2 = None, Diagnostics(status=f"error: {exc!r}", failed=True)
                    if pos2 is not None:
                        pos, nb, npairs = pos2, nb2, np2
                        diag = Diagnostics(status=f"{mode} ({'; '.join(why)})", iterations=diag2.iterations,
                                           fallback=mode)
                        break
                    why.append(f"{mode} {diag2.status}")
        if pos is None:
            self._streak += 1
            if not finite:
                ref = np.tile(np.r_[p0 if np.isfinite(p0).all() else np.zeros(2),
                                    psi_seed if math.isfinite(psi_seed) else 0.0], (N + 1, 1))
                psi_seed = float(ref[0, 2])
                if not np.isfinite(p0).all():
                    p0 = np.zeros(2)
            pos, name, check = self._brake(p0, ts, N, others, static_points, v0)
            diag = Diagnostics(status=f"{name}: {check['summary']} ({'; '.join(why)})", failed=True, fallback=name)
            self.last_check = check
        else:
            self._streak = 0
            # checked on first access of ``last_check`` (module docstring)
            self._check_args = (np.array(pos, dtype=float), np.array(p0, dtype=float), list(others),
                                static_points, st.margin, ts, diag.fallback in (None, "warm_start"))
        key = diag.fallback or diag.status
        self.counters[key] = self.counters.get(key, 0) + 1
        return self._finish(pos, psi_seed, diag, t0, nb, npairs)

    def _pairs_exact(self, p0, N, others, static_points, reach=None):
        """(required distance (m, P+V), d_now, point per step (N, P+V, 2), number of static
        pairs, their radii, lower bound of the distance to the static points left out) of every
        pair. With ``reach`` (the plan's largest distance from p0) static points farther than
        reach + d_safe_obstacle + margin + 5 m are left out: no plan within reach can come
        closer to them than its bound."""
        st = self.settings
        parts_q, parts_D, parts_now = [], [], []
        rad_in, far_lb = np.zeros(0), math.inf
        if static_points is not None and len(static_points):
            P, rad = _split_points(static_points)
            d0 = np.linalg.norm(P - p0, axis=1)
            if reach is not None:
                lb = d0 - reach - rad
                near = lb <= st.d_safe_obstacle + st.margin + 5.0
                if (~near).any():
                    far_lb = float(lb[~near].min())
                P, rad, d0 = P[near], rad[near], d0[near]
            rad_in = rad
            parts_q.append(np.broadcast_to(P[None], (N, len(P), 2)))
            parts_D.append(st.d_safe_obstacle + rad)
            parts_now.append(d0)
        for o in others:
            o = np.asarray(o, dtype=float).reshape(-1, 2)
            if len(o) == 0 or not np.isfinite(o).all():
                continue
            idx = np.minimum(np.arange(1, N + 1), len(o) - 1)
            parts_q.append(o[idx][:, None, :])
            parts_D.append(np.array([st.d_safe_vessel]))     # the braking exits: no extra (``plan``)
            parts_now.append(np.array([float(np.linalg.norm(o[0] - p0))]))
        if not parts_q:
            return np.zeros(0), np.zeros(0), np.zeros((N, 0, 2)), 0, rad_in, far_lb
        n_static = len(parts_D[0]) if (static_points is not None and len(static_points)) else 0
        return (np.concatenate(parts_D), np.concatenate(parts_now), np.concatenate(parts_q, axis=1), n_static,
                rad_in, far_lb)

    def check_plan(self, pos, p0, others, static_points, margin: float = 0.0, ts: float = 0.5,
                   grow: bool = False) -> dict:
        """Exact (Euclidean) check of a plan against every pair: the smallest distance to a
        vessel prediction and to a static point (minus its radius) over steps 1..N, and the
        worst intrusion into the stated guarantee min(D + margin, d_now - 0.02 [+ i v_recover
        ts when ``grow``]) (<= 1e-6: kept). Static points more than 5 m beyond their bound from
        anything the plan reaches are skipped (they cannot intrude); "min_static" is exact
        below that, a lower bound above it."""
        pos = np.asarray(pos, dtype=float)
        N = len(pos) - 1
        p0 = np.asarray(p0, dtype=float)[:2]
        reach = float(np.max(np.linalg.norm(pos - p0, axis=1))) if N >= 1 else 0.0
        D, now, Q, n_static, rad, far_lb = self._pairs_exact(p0, N, others, static_points, reach)
        out = {"min_vessel": math.inf, "min_static": math.inf, "intrusion": -math.inf, "kept": True,
               "intrusion_static": -math.inf, "intrusion_vessel": -math.inf}
        if D.size == 0 or N < 1:
            out["min_static"] = far_lb
            out["summary"] = "no pairs near"
            return out
        dist = np.linalg.norm(pos[1:, None, :] - Q, axis=2)                 # (N, pairs)
        base = np.maximum(now - 0.02, 0.05)[None, :]     # as the MILP's recovery rows
        if grow:
            base = base + self.settings.v_recover * ts * np.arange(1, N + 1)[:, None]
        req = np.minimum((D + margin)[None, :], base) * np.ones((N, 1))
        out["min_static"] = far_lb          # static points left out: a lower bound (> bound + 5 m)
        if n_static:
            out["min_static"] = min(float(np.min(dist[:, :n_static] - rad[None, :])), far_lb)
        if dist.shape[1] > n_static:
            out["min_vessel"] = float(np.min(dist[:, n_static:]))
        intr = req - dist
        out["intrusion"] = float(np.max(intr))
        if n_static:
            out["intrusion_static"] = float(np.max(intr[:, :n_static]))
        if dist.shape[1] > n_static:
            out["intrusion_vessel"] = float(np.max(intr[:, n_static:]))
        out["kept"] = out["intrusion"] <= 1e-6
        out["summary"] = (f"min distance {out['min_vessel']:.2f} m to vessels, {out['min_static']:.2f} m to "
                          f"static points, guarantee {'kept' if out['kept'] else 'NOT kept'}")
        return out

    def _ramp(self, p0, v_from, v_to, ts, N) -> np.ndarray:
        """Positions at t = i ts when the velocity changes at brake_decel from v_from to v_to
        (straight-line in velocity space), then stays."""
        a = self.settings.brake_decel
        t = ts * np.arange(N + 1)
        dv = np.asarray(v_to, float) - np.asarray(v_from, float)
        n = float(np.hypot(dv[0], dv[1]))
        T = n / a if n > 1e-12 else 0.0
        tc = np.minimum(t, T)
        acc = dv / T if T > 0 else np.zeros(2)
        pos = p0 + np.outer(tc, v_from) + 0.5 * np.outer(tc * tc, acc) + np.outer(t - tc, v_to)
        return pos

    def _brake(self, p0, ts, N, others, static_points, v0):
        """The braking exit (module docstring): (positions, "brake" or "evade", check)."""
        st = self.settings
        if v0 is None or not np.isfinite(np.asarray(v0, dtype=float)).all():
            prev = self._prev
            v0 = (prev[1] - prev[0]) / ts if prev is not None and len(prev) >= 2 else np.zeros(2)
        v0 = np.asarray(v0, dtype=float)[:2]
        sp = float(np.hypot(*v0))
        if sp > st.v_max:
            v0 = v0 * (st.v_max / sp)
            sp = st.v_max
        t = ts * np.arange(N + 1)
        cands = []
        if self._prev is not None and len(self._prev) >= 3:
            # along the previous plan (from its row 1, re-anchored at p0), braking from |v0|
            path = np.vstack([p0, p0 + (self._prev[2:] - self._prev[1])])
            seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
            cum = np.concatenate([[0.0], np.cumsum(seg)])
            Tb = sp / st.brake_decel
            tc = np.minimum(t, Tb)
            s_t = np.minimum(sp * tc - 0.5 * st.brake_decel * tc * tc, cum[-1])
            if cum[-1] > 1e-9:
                cands.append(np.column_stack([np.interp(s_t, cum, path[:, 0]), np.interp(s_t, cum, path[:, 1])]))
        cands.append(self._ramp(p0, v0, np.zeros(2), ts, N))
        cands.append(np.tile(p0, (N + 1, 1)))
        checks = [self.check_plan(c, p0, others, static_points) for c in cands]
        best = int(np.argmin([c["intrusion"] for c in checks]))
        if checks[best]["kept"]:
            # among the braking plans that keep the guarantee, the first (previous path, then
            # current velocity, then standing still)
            best = next(k for k, c in enumerate(checks) if c["kept"])
            return cands[best], "brake", checks[best]
        n_brake = len(cands)
        K = st.evade_directions
        th = 2 * np.pi * np.arange(K) / K
        for d in np.column_stack([np.cos(th), np.sin(th)]):
            c = self._ramp(p0, v0, st.evade_speed * d, ts, N)
            cands.append(c)
            checks.append(self.check_plan(c, p0, others, static_points))
        # static points first (walls are where they are; predictions are only predictions):
        # the candidates with the least intrusion into the static pairs, then among them the
        # least intrusion into the vessel pairs
        s_int = np.array([c["intrusion_static"] for c in checks])
        ok = np.nonzero(s_int <= max(float(s_int.min()), 0.0) + 1e-9)[0]
        best = int(ok[np.argmin([checks[k]["intrusion_vessel"] for k in ok])])
        return cands[best], ("brake" if best < n_brake else "evade"), checks[best]


    # --- internals ------------------------------------------------------------------------------
    def _extra_of(self, j: int) -> float:
        """The extra separation of ``others[j]`` in the current plan (``plan``'s other_margins)."""
        return float(self._extra[j]) if j < len(self._extra) else 0.0

    def _directions(self, p0, qq, vessel) -> np.ndarray:
        """Directions of the separation disjunction: (K, 2) for every pair ("axes"), or (pairs, K,
        2) with the vessel pairs' turned so that their first direction is the bearing from the
        other vessel's predicted position to the measured position ("bearing")."""
        st = self.settings
        S = _dirs(st.separation_sides)
        if st.separation_frame == "axes" or not vessel.any():
            return S
        out = np.broadcast_to(S, (len(qq),) + S.shape).copy()
        d = p0[None, :] - qq[vessel]
        th = np.arctan2(d[:, 1], d[:, 0])[:, None] + 2 * np.pi * np.arange(st.separation_sides)[None, :] / st.separation_sides
        out[vessel] = np.stack([np.cos(th), np.sin(th)], axis=2)
        return out

    def _vessel_within_reach(self, p0, N: int, ts: float, others, mask=None) -> bool:
        """Whether another vessel's prediction (those with ``mask`` True) comes within the plan's
        reach + d_safe + margin + its extra + two consistency bounds of p0: only then does
        ``plan_consistency`` apply."""
        st = self.settings
        p0 = np.asarray(p0, dtype=float)[:2]
        reach = st.v_max * ts * max(N, 0) + st.d_safe_vessel + st.margin + 2.0 * st.plan_consistency
        px, py = float(p0[0]), float(p0[1])
        for j, o in enumerate(others):
            if mask is not None and not mask[j]:
                continue
            o = np.ascontiguousarray(np.asarray(o, dtype=float).reshape(-1, 2)[:N + 1])
            if len(o) and np.isfinite(o).all() and planner_kernels.comes_within(o, px, py, reach + self._extra_of(j)):
                return True
        return False

    def _finish(self, pos, psi_seed, diag, t0, nb, npairs) -> LocalPlan:
        rp = self._ref_psi
        psi = headings_from_positions(pos, psi_seed, self.settings.heading_min_step,
                                      self.settings.heading_max_turn,
                                      rp if rp is not None and len(rp) == len(pos) else None)
        self._prev = pos.copy()
        diag.solve_time_s = time.perf_counter() - t0
        return LocalPlan(pos, np.column_stack([pos, psi]), diag, nb, npairs)

    def _clipped_rollout(self, p0, ref, ts, step_max):
        out = np.empty((len(ref), 2))
        out[0] = p0
        for i in range(1, len(ref)):
            d = ref[i] - out[i - 1]
            n = math.hypot(d[0], d[1])
            out[i] = out[i - 1] + (d if n <= step_max else d * (step_max / n))
        return out

    def _violates(self, pos, others, static_points) -> bool:
        st = self.settings
        if static_points is not None and len(static_points):
            P, rad = _split_points(static_points)
            dist = np.linalg.norm(pos[1:, None, :] - P[None], axis=2) - rad[None, :]
            if dist.min() < st.d_safe_obstacle - 1e-9:
                return True
        for o in others:
            o = np.asarray(o, dtype=float).reshape(-1, 2)
            if len(o):
                idx = np.minimum(np.arange(1, len(pos)), len(o) - 1)
                if np.linalg.norm(pos[1:] - o[idx], axis=1).min() < st.d_safe_vessel:
                    return True
        return False

    def _fallback(self, p0, ref, ts, others=(), static_points=None):
        st = self.settings
        N = len(ref) - 1
        name = st.fallback
        if name == "previous_slow" and self._prev is not None and len(self._prev) >= 2:
            prev = self._prev
            steps = np.diff(prev, axis=0)[1:]
            if len(steps) == 0:
                steps = np.zeros((1, 2))
            steps = np.vstack([steps, np.repeat(steps[-1:], max(N - len(steps), 0), axis=0)])[:N]
            pos = np.vstack([p0, p0 + np.cumsum(steps * st.fallback_speed_factor, axis=0)])
            if not self._violates(pos, others, static_points):
                return pos, "previous_slow"
            # the slowed previous plan would cut into d_safe: hold position instead
        if name == "global_clipped":
            return self._clipped_rollout(p0, ref, ts, st.v_max * ts), "global_clipped"
        return np.tile(p0, (N + 1, 1)), "hold"

    def _boxes(self, p0, ref, ts, mode="normal"):
        """Reach of p_i: disc(p0, R_i) intersected with the corridor box around p~_i."""
        st = self.settings
        N = len(ref) - 1
        R = st.v_max * ts * np.arange(N + 1)
        gap = np.max(np.abs(ref - p0), axis=1) - R
        wide = st.max_deviation if mode == "normal" else max(st.max_deviation, st.recover_deviation)
        if mode == "wide":
            wide = max(wide, st.wide_deviation)
        dev = wide + np.maximum(gap, 0.0)
        lo = np.maximum(p0 - R[:, None], ref - dev[:, None])
        hi = np.minimum(p0 + R[:, None], ref + dev[:, None])
        lo[0] = hi[0] = p0
        prev = self._prev
        if (mode == "normal" and st.plan_consistency > 0 and prev is not None and len(prev) == N + 1
                and N >= 2 and self._vessels_near):
            # consistency: rows 1..N-1 within plan_consistency (+ the current deviation from the
            # previous plan) of the previous plan's rows 2..N, the positions the others were told;
            # a box of half-width d / sqrt(2) per axis, so the Euclidean distance is <= d
            d = (st.plan_consistency + float(np.hypot(*(p0 - prev[1])))) / math.sqrt(2.0)
            lo2, hi2 = lo.copy(), hi.copy()
            lo2[1:N] = np.maximum(lo[1:N], prev[2:] - d)
            hi2[1:N] = np.minimum(hi[1:N], prev[2:] + d)
            if np.all(lo2 <= hi2 + 1e-12):
                lo, hi = lo2, np.maximum(hi2, lo2)
        return R, lo, hi

    def _pairs(self, p0, R, lo, hi, others, static_points, ts=0.5, mode="normal"):
        """Candidate separation pairs (i, q, d) before the direction pruning.

        d per pair: d_safe + margin, lowered for recovery when the measured position is
        already closer (d_now): "normal" min(d, d_now + i v_recover ts); "relaxed"
        min(d, d_now - 0.02) (keep the current clearance)."""
        st = self.settings
        N = len(R) - 1
        items_i, items_q, items_d, items_now = [], [], [], []
        step = np.arange(1, N + 1)
        if static_points is not None and len(static_points):
            P, rad = _split_points(static_points)
            # the radial prune below, applied once per point with the largest reach R_N and the
            # largest d a point can have (recovery only lowers it): the points it drops are
            # dropped at every step, so the pairs are the same, without tiling every point N times
            far = (np.linalg.norm(P - p0, axis=1) - R[N]
                   >= (st.d_safe_obstacle + st.margin + rad) / math.cos(math.pi / st.separation_sides) + 1e-9)
            if far.any():
                P, rad = P[~far], rad[~far]
            ii = np.repeat(step, len(P))
            qq = np.tile(P, (N, 1))
            items_i.append(ii); items_q.append(qq)
            items_d.append(np.tile(st.d_safe_obstacle + st.margin + rad, N))
            items_now.append(np.tile(np.linalg.norm(P - p0, axis=1), N))
        for j, o in enumerate(others):
            o = np.asarray(o, dtype=float).reshape(-1, 2)
            if len(o) == 0:
                continue
            idx = np.minimum(step, len(o) - 1)
            items_i.append(step); items_q.append(o[idx])
            items_d.append(np.full(N, st.d_safe_vessel + st.margin + self._extra_of(j)))
            items_now.append(np.full(N, float(np.linalg.norm(o[0] - p0))))
        if not items_i:
            return np.zeros(0, int), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool)
        n_st = len(items_i[0]) if (static_points is not None and len(static_points)) else 0
        ii = np.concatenate(items_i); qq = np.vstack(items_q); dd = np.concatenate(items_d)
        dnow = np.concatenate(items_now)
        close = dnow < dd
        if close.any():
            base = np.maximum(dnow[close] - 0.02, 0.05)
            if mode == "normal":
                dd[close] = np.minimum(dd[close], base + ii[close] * st.v_recover * ts)
            else:
                dd[close] = np.minimum(dd[close], base)
        # radial prune: farther than d/cos(pi/K) from the reach -> some direction always holds
        lim = dd / math.cos(math.pi / st.separation_sides) + 1e-9
        dist_disc = np.linalg.norm(p0 - qq, axis=1) - R[ii]
        dist_box = np.linalg.norm(np.maximum(np.maximum(lo[ii] - qq, qq - hi[ii]), 0.0), axis=1)
        keep = (dist_disc < lim) & (dist_box < lim)
        vessel = np.arange(len(ii)) >= n_st
        return ii[keep], qq[keep], dd[keep], vessel[keep]

    def _solve(self, p0, ref, ts, others, static_points, mode="normal"):
        global wallclock_hits
        st = self.settings
        t_start = getattr(self, "_t_plan", None) or time.perf_counter()
        N = len(ref) - 1
        R, blo, bhi = self._boxes(p0, ref, ts, mode)
        # the global reference itself (from the measured position): if it meets every
        # constraint, its cost is 0, the minimum of (8), so it is the optimum: no solve. Tested
        # first against the full separation distances, before the pairs are built: a pass
        # there passes the pairs' own test below (their distances are the same or lowered
        # for recovery), so the plan is the same, found in a fraction of the time.
        exact = np.vstack([p0, ref[1:]])
        if self._clear_of_all(exact, blo, bhi, ts, others, static_points, R[N]):
            self.last_timing["rounds"] = 0
            return exact, Diagnostics(status="optimal (reference feasible)"), 0, 0
        ii, qq, dd, ves = self._pairs(p0, R, blo, bhi, others, static_points, ts, mode)
        S = self._directions(p0, qq, ves)
        # per pair and direction: range of n . (p - q) over the reach of p_i
        nq = _project(qq, S)
        Ri = R[ii][:, None]
        np0 = _project(p0, S)
        Sx, Sy = (S[:, 0], S[:, 1]) if S.ndim == 2 else (S[:, :, 0], S[:, :, 1])
        lo_x, hi_x, lo_y, hi_y = blo[ii, :1], bhi[ii, :1], blo[ii, 1:], bhi[ii, 1:]
        box_max = np.maximum(Sx * lo_x, Sx * hi_x) + np.maximum(Sy * lo_y, Sy * hi_y)
        box_min = np.minimum(Sx * lo_x, Sx * hi_x) + np.minimum(Sy * lo_y, Sy * hi_y)
        gmax = np.minimum(np0 + Ri, box_max) - nq
        gmin = np.maximum(np0 - Ri, box_min) - nq
        always = (gmin >= dd[:, None] - 1e-9).any(axis=1)
        ii, qq, dd, gmax, gmin = ii[~always], qq[~always], dd[~always], gmax[~always], gmin[~always]
        if S.ndim == 3:
            S = S[~always]
        possible = gmax >= dd[:, None] + 1e-9
        if possible.size and not possible.any(axis=1).all():
            return None, Diagnostics(status="infeasible (separation unreachable)", failed=True), 0, int(len(ii))
        bigM = dd[:, None] - gmin  # > 0 where not always satisfied
        n_pairs = len(ii)
        vcap = st.v_max * ts * math.cos(math.pi / st.speed_sides)
        V = _dirs(st.speed_sides)

        def meets_all(c) -> bool:
            """Speed, corridor and Euclidean separation to every pair."""
            steps = np.diff(c, axis=0)
            if np.max(steps @ V.T) > vcap + 1e-7 or np.any(c < blo - 1e-7) or np.any(c > bhi + 1e-7):
                return False
            if st.v_min > 0 and np.min(np.linalg.norm(steps, axis=1)) < st.v_min * ts - 1e-7:
                return False
            return not n_pairs or bool(np.all(np.linalg.norm(c[ii] - qq, axis=1) >= dd - 1e-7))

        # the reference against the pairs (their recovery distances; see above)
        if meets_all(exact):
            self.last_timing["rounds"] = 0
            return exact, Diagnostics(status="optimal (reference feasible)"), 0, n_pairs

        # a candidate that satisfies everything (speed, corridor, Euclidean separation) is a
        # valid plan: returned if the solver runs out of time
        cands = self._candidates(p0, ref, ts)
        valid = next((c for c in cands if meets_all(c)), None)
        # obvious sides: where a candidate clears a pair through direction m*, only m* and its
        # side_window neighbours stay free (a restriction: the plan stays safe)
        possible_full = possible.copy()
        restricted = False
        if st.side_window >= 0 and n_pairs and valid is not None:
            restricted = True
            K = st.separation_sides
            fixed = np.zeros(n_pairs, dtype=bool)
            for c in ([valid] if valid is not None else []):  # only a plan valid for all pairs
                sep = np.where(possible, _project(c[ii] - qq, S), -np.inf)
                m_star = np.argmax(sep, axis=1)
                clear = (sep[np.arange(n_pairs), m_star] >= dd + 1e-7) & ~fixed
                if not clear.any():
                    continue
                off = (np.arange(K)[None, :] - m_star[:, None]) % K
                off = np.minimum(off, K - off)
                keep = off <= st.side_window
                possible[clear] &= keep[clear]
                fixed |= clear
        pairs = (ii, qq, dd, possible, bigM, S)

        # --- lazy constraint generation -----------------------------------------------------
        # Start with the pairs near the reference / the warm-start candidates; solve; add every
        # pair the plan violates (Euclidean distance < d_safe) plus its neighbourhood; repeat.
        near_lim = dd / math.cos(math.pi / st.separation_sides) + st.active_margin
        active = np.zeros(n_pairs, dtype=bool)
        if st.lazy:
            for c in cands + [ref]:
                active |= np.linalg.norm(c[ii] - qq, axis=1) < near_lim
        else:
            active[:] = True

        def give_up(status, iters, nb):
            if valid is not None:
                return valid.copy(), Diagnostics(status=status, iterations=iters, fallback="warm_start"), nb, n_pairs
            return None, Diagnostics(status=status, iterations=iters, failed=True), nb, n_pairs

        iters_total, rounds = 0, 0
        while True:
            rounds += 1
            left = st.time_limit - (time.perf_counter() - t_start)
            if left <= 1e-3:   # the wall-clock safety net (machine dependent; never in S1-S6)
                wallclock_hits += 1
                return give_up("wallclock limit reached", iters_total, 0)
            idx = np.nonzero(active)[0]
            pos, status_s, iters, nb = self._solve_subset(p0, ref, ts, R, blo, bhi, pairs, idx, cands, left)
            iters_total += iters
            if pos is None:
                if status_s == "infeasible" and restricted:
                    restricted = False   # the side restriction was too tight: all directions
                    pairs = (ii, qq, dd, possible_full, bigM, S)
                    continue
                if status_s == "infeasible":
                    return None, Diagnostics(status=status_s, iterations=iters_total, failed=True), nb, n_pairs
                if status_s == "wallclock":
                    wallclock_hits += 1
                    return give_up("wallclock limit reached", iters_total, nb)
                return give_up(status_s, iters_total, nb)
            if n_pairs == 0:
                break
            dist = np.linalg.norm(pos[ii] - qq, axis=1)
            viol = (dist < dd - 1e-6) & ~active
            if not viol.any():
                break
            if status_s == "wallclock":
                wallclock_hits += 1
                return give_up("wallclock limit reached (plan violates lazy pairs)", iters_total, nb)
            if rounds >= st.max_rounds:
                active[:] = True  # last round: the full model
            else:
                active |= viol | (dist < near_lim)
        self.last_timing["rounds"] = rounds
        if status_s == "wallclock":
            wallclock_hits += 1
            status_s = "wallclock limit reached (best incumbent)"
        return pos, Diagnostics(status=status_s, iterations=iters_total), nb, n_pairs

    def _clear_of_all(self, c, blo, bhi, ts, others, static_points, reach) -> bool:
        """Whether the plan c (N+1, 2) meets the speed polygon, the corridor boxes, v_min and
        the full separation (d_safe + margin + radius from every static point, d_safe + margin
        + extra from every other vessel's prediction at each step): ``meets_all`` of ``_solve``
        with the distances before any recovery lowering and no pair pruned."""
        st = self.settings
        steps = np.diff(c, axis=0)
        vcap = st.v_max * ts * math.cos(math.pi / st.speed_sides)
        if np.max(steps @ _dirs(st.speed_sides).T) > vcap + 1e-7:
            return False
        # the rest compiled (planner_kernels): the same comparisons, thresholds formed here
        c = np.ascontiguousarray(c, dtype=float)
        if not planner_kernels.boxes_and_min_speed_ok(c, np.ascontiguousarray(blo, dtype=float),
                                                      np.ascontiguousarray(bhi, dtype=float),
                                                      st.v_min * ts - 1e-7 if st.v_min > 0 else -math.inf):
            return False
        if static_points is not None and len(static_points):
            P, rad = _split_points(static_points)
            need = st.d_safe_obstacle + st.margin + rad
            if not planner_kernels.static_clear(c, np.ascontiguousarray(P), np.ascontiguousarray(need), float(reach)):
                return False
        for j, o in enumerate(others):
            o = np.ascontiguousarray(np.asarray(o, dtype=float).reshape(-1, 2))
            if len(o) == 0:
                continue
            if not planner_kernels.vessel_clear(c, o, st.d_safe_vessel + st.margin + self._extra_of(j) - 1e-7):
                return False
        return True

    def _candidates(self, p0, ref, ts):
        """Warm-start candidates: shifted previous plan and the speed-clipped global reference."""
        st = self.settings
        N = len(ref) - 1
        vcap = st.v_max * ts * math.cos(math.pi / st.speed_sides)
        out = []
        if self._prev is not None and len(self._prev) == N + 1 and N >= 2:
            prev = self._prev
            out.append(np.vstack([p0, prev[2:], prev[-1:] + (prev[-1:] - prev[-2:-1])]))
            out.append(np.vstack([p0, prev[2:], prev[-1:]]))   # last point held: safe for static points
        out.append(self._clipped_rollout(p0, ref, ts, vcap))
        out.append(np.tile(p0, (N + 1, 1)))   # stop here: often valid when the others are not
        return out

    def _solve_subset(self, p0, ref, ts, R, blo, bhi, pairs, idx, cands, time_left):
        """Build the MILP with the separation pairs idx and solve it. Returns (pos, status, iters, nb)."""
        st = self.settings
        N = len(ref) - 1
        ii_all, qq_all, dd_all, poss_all, M_all, S = pairs
        ii, qq, dd, poss, bigM = ii_all[idx], qq_all[idx], dd_all[idx], poss_all[idx], M_all[idx]
        if S.ndim == 3:
            S = S[idx]
        nx = 2 * N
        e0 = nx
        a0 = nx + N                            # smoothing epigraph columns a_1 .. a_{N-1}
        Na = N - 1 if (st.smoothing_weight > 0 and N >= 2) else 0
        ncols = nx + N + Na
        # binaries of the separation pairs: one per possible direction
        pk, pm = np.nonzero(poss)              # pair index (local), direction
        nb_sep = len(pk)
        bcol = ncols + np.arange(nb_sep)
        use_vmin = st.v_min > 0
        Kl = st.speed_lower_sides if use_vmin else 0
        lowc0 = ncols + nb_sep
        ntot = lowc0 + N * Kl
        cost = np.zeros(ntot)
        w = np.ones(N); w[-1] = st.terminal_weight
        cost[e0:e0 + N] = w
        cost[a0:a0 + Na] = st.smoothing_weight
        inf = highspy.kHighsInf
        lo = np.concatenate([blo[1:].ravel(), np.zeros(N + Na), np.zeros(ntot - ncols)])
        hi = np.concatenate([bhi[1:].ravel(), np.full(N + Na, inf), np.ones(ntot - ncols)])
        integ = np.zeros(ntot, dtype=np.int32)
        integ[ncols:] = 1

        blocks = []  # (width, cols (r, w), vals (r, w), lo (r,), hi (r,))
        cxs = 2 * np.arange(N); cys = cxs + 1
        # objective epigraph: e_i + n.p_i >= n.p~_i
        ND = _norm_dirs(st.objective_norm)
        K = len(ND)
        rI = np.repeat(np.arange(N), K); rM = np.tile(np.arange(K), N)
        blocks.append((np.column_stack([cxs[rI], cys[rI], e0 + rI]),
                       np.column_stack([ND[rM, 0], ND[rM, 1], np.ones(len(rI))]),
                       np.einsum("ij,ij->i", ND[rM], ref[1:][rI]), np.full(len(rI), inf)))
        # smoothing epigraph: a_i >= n.(p_{i+1} - 2 p_i + p_{i-1}), i = 1..N-1, p_0 = measured
        if Na:
            rI = np.repeat(np.arange(1, N), K); rM = np.tile(np.arange(K), N - 1)
            nd = ND[rM]
            first = rI == 1
            # columns: p_{i+1} = cxs[i], p_i = cxs[i-1], p_{i-1} = cxs[i-2] (absent for i = 1)
            c_prev = np.where(first, cxs[rI], cxs[np.maximum(rI - 2, 0)])
            c_prevy = np.where(first, cys[rI], cys[np.maximum(rI - 2, 0)])
            v_prev = np.where(first[:, None], 0.0, -nd)   # i = 1: a zero coefficient on p_2
            blocks.append((np.column_stack([a0 + rI - 1, cxs[rI], cys[rI], cxs[rI - 1], cys[rI - 1],
                                            c_prev, c_prevy]),
                           np.column_stack([np.ones(len(rI)), -nd, 2 * nd, v_prev]),
                           np.where(first, nd @ p0, 0.0), np.full(len(rI), inf)))
        # speed upper bound (inscribed polygon)
        V = _dirs(st.speed_sides)
        vcap = st.v_max * ts * math.cos(math.pi / st.speed_sides)
        Kv = len(V)
        blocks.append((np.column_stack([np.full(Kv, cxs[0]), np.full(Kv, cys[0])]), V.copy(),
                       np.full(Kv, -inf), vcap + V @ p0))
        if N >= 2:
            rI = np.repeat(np.arange(1, N), Kv); rM = np.tile(np.arange(Kv), N - 1)
            blocks.append((np.column_stack([cxs[rI], cys[rI], cxs[rI] - 2, cys[rI] - 2]),
                           np.column_stack([V[rM], -V[rM]]), np.full(len(rI), -inf), np.full(len(rI), vcap)))
        if use_vmin:
            Lq = _dirs(Kl, math.pi / Kl)
            Mv = (st.v_min + st.v_max) * ts
            cb0 = lowc0 + np.arange(Kl)
            blocks.append((np.column_stack([np.full(Kl, cxs[0]), np.full(Kl, cys[0]), cb0]),
                           np.column_stack([Lq, np.full(Kl, -Mv)]),
                           st.v_min * ts - Mv + Lq @ p0, np.full(Kl, inf)))
            if N >= 2:
                rI = np.repeat(np.arange(1, N), Kl); rM = np.tile(np.arange(Kl), N - 1)
                blocks.append((np.column_stack([cxs[rI], cys[rI], cxs[rI] - 2, cys[rI] - 2, lowc0 + rI * Kl + rM]),
                               np.column_stack([Lq[rM], -Lq[rM], np.full(len(rI), -Mv)]),
                               np.full(len(rI), st.v_min * ts - Mv), np.full(len(rI), inf)))
            rows = lowc0 + np.arange(N * Kl).reshape(N, Kl)
            blocks.append((rows, np.ones((N, Kl)), np.ones(N), np.full(N, inf)))
        # separation: n.p_i - M b >= d + n.q - M
        if nb_sep:
            i_loc = ii[pk] - 1
            Mk = bigM[pk, pm]
            Sk = S[pm] if S.ndim == 2 else S[pk, pm]
            blocks.append((np.column_stack([cxs[i_loc], cys[i_loc], bcol]),
                           np.column_stack([Sk[:, 0], Sk[:, 1], -Mk]),
                           dd[pk] + np.einsum("ij,ij->i", Sk, qq[pk]) - Mk, np.full(nb_sep, inf)))
        # assemble CSR; the sum rows of the separation pairs have variable width
        cols_l, vals_l, lens_l, lo_l, hi_l = [], [], [], [], []
        for c, v, l, u in blocks:
            cols_l.append(c.ravel()); vals_l.append(v.ravel())
            lens_l.append(np.full(len(c), c.shape[1])); lo_l.append(l); hi_l.append(u)
        if nb_sep:
            cols_l.append(bcol); vals_l.append(np.ones(nb_sep))
            lens_l.append(np.bincount(pk, minlength=len(idx))); lo_l.append(np.ones(len(idx)))
            hi_l.append(np.full(len(idx), inf))
        a_index = np.concatenate(cols_l).astype(np.int32)
        a_value = np.concatenate(vals_l).astype(float)
        lens = np.concatenate(lens_l)
        starts = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int32)
        rlo = np.concatenate(lo_l).astype(float); rhi = np.concatenate(hi_l).astype(float)
        rlo[rlo == -np.inf] = -inf; rhi[rhi == np.inf] = inf
        # a fresh instance per solve (0.1 ms): HiGHS's time_limit is checked against the
        # instance's cumulative clock, so a reused instance times out early
        self._h = None
        h = self._highs()
        h.setOptionValue("time_limit", float(max(time_left, 1e-3)))
        status = h.passModel(ntot, len(rlo), len(a_index), 2, 1, 0.0, cost, lo, hi, rlo, rhi,
                             starts, a_index, a_value, integ)
        nb = nb_sep + N * Kl
        if status == highspy.HighsStatus.kError:
            return None, "error: passModel", 0, nb

        if st.warm_start and nb > 0:
            sol = self._warm_vector(p0, ref, ts, blo, bhi, ii, qq, dd, S, poss, pk, pm, ncols, lowc0, Kl,
                                    ntot, cands, vcap, V, a0, Na)
            if sol is not None:
                self.last_timing["warm_status"] = str(h.setSolution(ntot, np.arange(ntot, dtype=np.int32), sol))

        t_run = time.perf_counter()
        h.run()
        self.last_timing["run_s"] = self.last_timing.get("run_s", 0.0) + time.perf_counter() - t_run
        ms = h.getModelStatus()
        info = h.getInfo()
        iters = int(max(info.simplex_iteration_count, 0))
        feasible = info.primal_solution_status == 2
        MS = highspy.HighsModelStatus
        if ms == MS.kTimeLimit:
            status_s = "wallclock"       # the safety net; the caller counts it
            if not feasible:
                return None, status_s, iters, nb
        elif ms == MS.kOptimal and feasible:
            status_s = "optimal"
        elif feasible and ms in (MS.kInterrupt, MS.kSolutionLimit, MS.kIterationLimit):
            status_s = "work_limit"      # deterministic node / solution limit: best incumbent
        else:
            return None, h.modelStatusToString(ms).lower(), iters, nb
        x = np.asarray(h.getSolution().col_value)
        if nb:
            # polish: binaries fixed at the incumbent's values, the LP solved to optimality.
            # A MIP stopped at its gap or node limit leaves the continuous part suboptimal by
            # up to the gap (centimetres), which turns into heading noise through eq. (12);
            # the polished plan is the exact optimum for the chosen sides (deterministic, ~1 ms).
            xb = np.round(x[ncols:])
            lp = self._highs()
            lp.setOptionValue("time_limit", 1e30)
            lo_p, hi_p = lo.copy(), hi.copy()
            lo_p[ncols:] = xb
            hi_p[ncols:] = xb
            if lp.passModel(ntot, len(rlo), len(a_index), 2, 1, 0.0, cost, lo_p, hi_p, rlo, rhi,
                            starts, a_index, a_value, np.zeros(ntot, dtype=np.int32)) != highspy.HighsStatus.kError:
                lp.run()
                if lp.getModelStatus() == MS.kOptimal:
                    x = np.asarray(lp.getSolution().col_value)
                    iters += int(max(lp.getInfo().simplex_iteration_count, 0))
        return np.vstack([p0, x[:nx].reshape(N, 2)]), status_s, iters, nb

    def _warm_vector(self, p0, ref, ts, blo, bhi, ii, qq, dd, S, poss, pk, pm, ncols, lowc0, Kl, ntot,
                     cands, vcap, V, a0=0, Na=0):
        """Full solution vector of the best feasible warm-start candidate (None if none)."""
        st = self.settings
        N = len(ref) - 1
        ND = _norm_dirs(st.objective_norm)
        w = np.ones(N); w[-1] = st.terminal_weight
        best, best_cost, best_sep = None, np.inf, None
        for c in cands:
            steps = np.diff(c, axis=0)
            if np.max(steps @ V.T) > vcap + 1e-7:
                continue
            if st.v_min > 0 and np.min(np.linalg.norm(steps, axis=1)) < st.v_min * ts + 1e-7:
                continue
            if np.any(c < blo - 1e-7) or np.any(c > bhi + 1e-7):
                continue
            sep = _project(c[ii] - qq, S) if len(ii) else np.zeros((0, S.shape[-2]))
            if len(ii) and not ((sep >= dd[:, None] + 1e-7) & poss).any(axis=1).all():
                continue
            cost = float(w @ np.max((ref[1:] - c[1:]) @ ND.T, axis=1))
            if Na:
                cost += st.smoothing_weight * float(np.sum(_second_diff_norm(c, ND)))
            if cost < best_cost:
                best, best_cost, best_sep = c, cost, sep
        if best is None:
            return None
        x = np.zeros(ntot)
        x[:2 * N] = best[1:].ravel()
        x[2 * N:3 * N] = np.max((ref[1:] - best[1:]) @ ND.T, axis=1)
        if Na:
            x[a0:a0 + Na] = _second_diff_norm(best, ND)
        if len(ii):
            val = np.where(poss, best_sep, -np.inf)
            choice = np.argmax(val, axis=1)          # direction chosen per pair
            bcol = ncols + np.arange(len(pk))
            x[bcol[pm == choice[pk]]] = 1.0
        if Kl:
            Lq = _dirs(Kl, math.pi / Kl)
            steps = np.diff(best, axis=0)
            x[lowc0 + np.arange(N) * Kl + np.argmax(steps @ Lq.T, axis=1)] = 1.0
        return x
