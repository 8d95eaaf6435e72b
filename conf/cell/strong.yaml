# The virtual test cell in the STRONG regime (DESIGN.md §6): a 40 kPa ejector and good seals, whose
# static budget (~4x the weight of 1.3 kg) holds most fast transports, so every planner of Table 1
# plans the same motion here (results/strong/README.md). The paper regime (conf/cell/paper.yaml)
# extends this file. HIDDEN physics: nothing outside src/gompst/cell may read this group; the
# learner and the planner know only the datasheet (conf/gripper) and the logs.
# Every randomised quantity is given as `nominal` plus a per-trial `range: [low, high]`; each trial
# draws uniformly in the range with an explicit numpy Generator. The physical basis of each value
# is in the comment and in results/cell/README.md.
timestep_s: 0.001              # physics step; DESIGN §6 asks for <= 1 ms (cup/pneumatic modes >= 5 ms)
gravity_m_s2: 9.81
p_atm_kpa: 101.325             # ambient pressure (standard atmosphere)

control:                       # UR CB3 joint servo: 125 Hz setpoints (servoj), fast inner loop
  command_period_s: 0.008      # RTDE / servoj rate
  command_delay_periods: 1     # servoj interpolates towards the newest setpoint: one-period lag
  natural_frequency_rad_s: 40.0  # inner-loop bandwidth ~6 Hz: mm-level tracking error on fast moves
  damping_ratio: 1.0

pneumatics:
  ejector_vacuum_kpa:          # ultimate (zero-flow) gauge vacuum of a small single-stage ejector
    nominal: 40.0              # (VacMotion MSV-class at low supply pressure: 40-60 kPa typical)
    range: [38.0, 42.0]
  ejector_flow_nl_min: 9.0     # free suction flow at atmosphere; linear flow curve to zero at ultimate vacuum
  manifold_volume_cm3: 12.0    # manifold block + sensor port (6 cm3) + hose to the ejector (Ø4 x 0.5 m)
  cup_volume_cm3: 1.2          # Ø30 flat cup interior + its fitting
  tube_conductance_nl_min_kpa: 1.0  # cup fitting into the manifold block, laminar; cup-manifold time constant ~0.7 ms
  discharge_coefficient: 0.6   # sharp-edged orifice
  air_density_kg_m3: 1.2
  base_leak_mm2:               # "leaky seals": per-cup equivalent leak hole (surface roughness, lip wear)
    nominal: 0.09              # gives ~25 kPa gauge at the cups in a static hold (~4x a 1.3 kg weight)
    range: [0.075, 0.105]
  max_leak_mm2: 25.0           # a cup fully lifted off: leak area saturates at the tube/lip opening

cup:
  friction_mu:                 # elastodur lip on dry machined steel (0.5-0.7)
    nominal: 0.6
    range: [0.5, 0.7]
  static_friction_ratio: 1.0   # static / kinetic friction: 1 = pure Coulomb (this cell)
  restick_time_s: 0.02         # no-slip time before a slid lip has its static friction back
  axial_stiffness_n_m:         # lip compression stiffness: ~1.3 mm compression under a cup's ~13 N vacuum pull
    nominal: 10000.0
    range: [8500.0, 11500.0]
  axial_damping_n_s_m: 60.0    # elastomer lip loss: c/k ~ 6 ms
  shear_stiffness_n_m:         # lateral lip/wall stiffness of a short flat cup (~1/2 of axial)
    nominal: 5000.0
    range: [4250.0, 5750.0]
  shear_damping_n_s_m: 30.0
  seal_compression_mm: 0.6     # seal limit: below this lip compression the interface starts to leak
  peel_length_mm: 0.2          # leak area grows as exp(lost compression / this) (Persson & Yang 2008)
  shear_peel_ratio: 0.1        # lip edge lift per unit shear deflection (short stiff flat-cup wall)
  peel_time_constant_s: 0.04   # viscoelastic lip (elastomer relaxation, tens to ~100 ms): the whole
                               # interface leak (peel + slip channels) follows its target with it,
                               # a progressive leak over tens of ms before the vent (paper: cups
                               # deform > 0.1 s before failing); was 25 ms, too fast a warning
  slip_limit_mm: 0.4           # lip sliding past this distance breaks the lip's contact line
  slip_leak_mm2_per_mm: 0.5    # leak area per mm of slip beyond the slip limit: a channel of the
                               # ~1 mm lip contact width by ~0.5 mm mean lift of a sliding lip edge

block:
  placement_offset_mm: 3.0     # grasp offset of the block centre from the gripper axis, per axis, +-
  yaw_offset_deg: 3.0          # grasp yaw error, +-

sensor:                        # Adafruit MPRLS on the manifold
  rate_hz: 166.667             # ~167 Hz sample rate (6 ms)
  lag_s: 0.004                 # port/tube + sensor filtering, first order
  noise_kpa:                   # RMS noise of the reading
    nominal: 0.05
    range: [0.03, 0.08]
  quantum_kpa: 0.01            # the MPRLS reports hPa with two decimals

outcome:
  separation_mm: 10.0          # drop confirmation only: block moved 1 cm from its grasp pose. The
                               # true separation (t_fail_s) is earlier: the grasp is lost when no
                               # cup holds (lip on the face with >= 5 % of its static vacuum)
  settle_s: 0.25               # rest at the start of every run (grasp confirmed, pressure steady)

execute:                       # running a planned trajectory (evaluation)
  hold_s: 0.5                  # hold at the goal so late failures show

lift:                          # the data-collection lift (DESIGN §6 "Lift")
  height_m: 0.30               # vertical straight line
  v_max_m_s: 1.5               # path-speed limit, lowered per angle so no joint exceeds 95 % of pi rad/s
  hold_s: 0.6                  # hold at the top so late failures show
  start_xyz_m: [0.60, 0.10, 0.10]  # tool origin at the start (0 deg), base frame: arm extended, ~1 m/s lifts
  start_raise_m: 0.10          # + this x sin(angle): the forearm clears the table at side grasps

calibration:                   # settings of the calibration experiments (stages/cell_calibration.py),
                               # what the experimenter does to the cell, not its physics
  history_pull_n: 30.0         # property 5: peak of the short and the sustained pull, 1.3 kg top-down
