# The time-optimising SQP planner (src/gompst/planner, docs/planner.md).
t_step_s: 0.024                # waypoint spacing, an integer multiple of the 8 ms controller period
d_safe: 0.5                    # GOMP-ST threshold on g_theta (headline variant)
h: 6                           # GOMP-ST history length of the headline model
collision_margin_m: 0.01       # signed distance kept between robot/gripper/block and every obstacle
pairs_per_waypoint: 3          # collision rows per waypoint: the nearest (body, obstacle) pairs
max_motion_time_s: 6.0         # the horizon search gives up above this motion time
horizon_growth: 1.1            # geometric growth of H while bracketing the smallest feasible H
capacity_block: 4              # compiled QP of horizon H: N = smallest multiple of this >= H + 1
reference_start: true          # suction presets: start from the J-GOMP motion at H_0 (docs/planner.md)
warm_from_failures: true       # growing H: start from the last failed shorter horizon, slowed down
horizon_gallop: true           # step down from a feasible H by 1, 2, 4, ... (else by 1)
scaled_estimate: false         # opt-in start at the slowed-down J-GOMP estimate (docs/planner.md)
cold_retries: 0                # retries of a warm failure just below the answer from cold
solver: CLARABEL               # QP solver (OSQP measured unreliable here: docs/planner.md)
solver_options:                # Clarabel settings for every QP (benchmarks/README.md)
  iterative_refinement_enable: false  # -35 % per solve; dynamics residuals stay ~1e-11
  tol_gap_abs: 1.0e-6          # (default 1e-8) 15 -> 13.6 interior-point iterations per QP;
  tol_gap_rel: 1.0e-6          # feasibility tolerances stay at 1e-8 (benchmarks/README.md)
sqp:                           # trust region / l1 penalty (gompst.planner.sqp.SQPSettings)
  max_iterations: 25
  trust_initial: 0.3           # trust box in units of (1 rad, qd_max, qdd_max)
  penalty_initial: 1.0e5
  penalty_max: 1.0e8
  constraint_tol: 1.0e-4       # accepted non-linear violation (m, m/s^2 or logit)
  group_margins:               # the QP aims this far inside a group's bound (row units; else 1e-3)
    learned_suction: 0.03      # logit: odds x 0.97 (0.1 saved more QPs, lengthened grid answers)
  extrapolate_limit: true      # stop a horizon whose violation falls too slowly for the limit
  extrapolate_factor: 2.0      # ... i.e. would need more than this x the iterations left
  extrapolate_window: 3        # ... judged over this many accepted steps
  backtrack_steps: [0.5, 0.25] # fractions of a rejected step tried before the trust box shrinks
  lazy_trials: true            # trial points: cheapest group first, stop once rejected (same steps)
