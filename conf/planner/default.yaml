# The time-optimising SQP planner (src/gompst/planner, docs/planner.md): gompst.planner.
# PlannerSettings / SQPSettings, built by gompst.config.settings. Every knob has its value here only.
t_step_s: 0.024                # waypoint spacing, an integer multiple of the 8 ms controller period
d_safe: 0.5                    # GOMP-ST threshold on g_theta (headline variant; `gompst plan` default)
h: 6                           # GOMP-ST history length of the headline model
collision_margin_m: 0.01       # signed distance kept between robot/gripper/block and every obstacle
pairs_per_waypoint: 3          # collision rows per waypoint: the nearest (body, obstacle) pairs
collision_check_period_s: 0.001  # margin kept on the setpoint stream sampled at this period (null: waypoints only; docs/planner.md)
max_motion_time_s: 6.0         # the horizon search gives up above this motion time
horizon_growth: 1.1            # geometric growth of H while bracketing the smallest feasible H
capacity_block: 4              # compiled QP of horizon H: N = smallest multiple of this >= H + 1
reference_start: true          # suction presets: start from the J-GOMP motion at H_0 (docs/planner.md)
warm_from_failures: true       # growing H: start from the last failed shorter horizon, slowed down
horizon_gallop: true           # step down from a feasible H by 1, 2, 4, ... (else by 1)
scaled_estimate: false         # opt-in start at the slowed-down J-GOMP estimate (docs/planner.md)
min_acceleration_estimate: false  # with scaled_estimate: refine it by minimum-acceleration QPs
cold_retries: 0                # retries of a warm failure just below the answer from cold
solver: CLARABEL               # QP solver (OSQP measured unreliable here: docs/planner.md)
solver_options:                # Clarabel settings for every QP (benchmarks/README.md)
  iterative_refinement_enable: false  # -35 % per solve; dynamics residuals stay ~1e-11
  tol_gap_abs: 1.0e-6          # (default 1e-8) 15 -> 13.6 interior-point iterations per QP;
  tol_gap_rel: 1.0e-6          # feasibility tolerances stay at 1e-8 (benchmarks/README.md)
sqp:                           # trust region / l1 penalty (gompst.planner.sqp.SQPSettings)
  max_iterations: 25           # per horizon, warm-started
  cold_max_iterations: 8       # per horizon without a feasible neighbour (retried warm later)
  trust_initial: 0.3           # trust box in units of (1 rad, qd_max, qdd_max)
  trust_min: 1.0e-3            # below it the SQP stops (done, or raise the penalty)
  trust_max: 2.0
  trust_grow: 2.0              # trust box x this after a step with ratio >= grow_ratio
  trust_shrink: 0.3            # ... and x this after a rejected step
  accept_ratio: 0.1            # accept a step at actual / predicted merit decrease >= this
  grow_ratio: 0.75
  penalty_initial: 1.0e5       # l1 penalty mu on the non-linear violations
  penalty_growth: 10.0         # mu x this when stalled while infeasible ...
  penalty_max: 1.0e8           # ... up to this, then the horizon is infeasible
  constraint_tol: 1.0e-4       # accepted non-linear violation (m, m/s^2 or logit)
  linear_tol: 1.0e-7           # accepted linear-row residual of a warm start checked without a QP
  linearisation_margin: 1.0e-3 # the QP aims this far inside a bound (row units) ...
  group_margins:               # ... or this far for the named groups
    learned_suction: 0.03      # logit: odds x 0.97 (0.1 saved more QPs, lengthened grid answers)
  improvement_tol: 1.0e-5      # a predicted decrease below this is negligible
  projection_trust: 1.0e3      # iteration 0: effectively unbounded trust box (a projection)
  projection_trust_retry: 10.0 # ... retried with this box after a numerical solver failure
  stall_ratio: 0.95            # crawling: worst violation not below this x its value ...
  stall_window: 5              # ... this many accepted steps ago
  extrapolate_limit: true      # stop a horizon whose violation falls too slowly for the limit
  extrapolate_factor: 2.0      # ... i.e. would need more than this x the iterations left
  extrapolate_window: 3        # ... judged over this many accepted steps
  stop_when_feasible: true     # return at the first accepted iterate that satisfies every row
  backtrack_steps: [0.5, 0.25] # fractions of a rejected step tried before the trust box shrinks
  lazy_trials: true            # trial points: cheapest group first, stop once rejected (same steps)
uod_toppra:                    # the practitioner's baseline (gompst.planner.uod_toppra, docs/planner.md)
  clearance_m: 0.05            # traverse height: highest obstacle top + block height + this
  clearance_step_m: 0.05       # ... raised by this while the spline path collides ...
  max_raises: 6                # ... at most this many times
  vertical_points: 0           # IK waypoints inside each vertical segment (more: straighter, jerkier spline)
  check_samples: 240           # configurations of the spline checked for collision
  gridpoints: 200              # TOPP-RA path discretisation (intervals)
  polytope_polar: 12           # suction polytope: meridian rays (15 deg) ...
  polytope_azimuths: 12        # ... x points per ring: 216-240 faces, radial error 5 %
  smoothing_step_s: 0.008      # jerk: box filter on the path parameter, width in these steps ...
  max_smoothing_s: 0.4         # ... up to this
  slow_down: 1.03              # time law x this per failed independent check
