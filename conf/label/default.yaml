# Labeling and augmentation (src/gompst/data/label.py, augment.py; paper §4.3).
t_step_s: 0.024                # window sample spacing = the planner's step (3 x 8 ms)
h_values: [1, 6]               # one processed data set per history length h
train_fraction: 0.8            # 80/20 split by trajectory (lift), stratified by mass and outcome
seed: ${seed}                  # split and augmentation Generator
epsilon: 0.05                  # augmentation: each copy scaled by 1 +- eps, eps ~ U(0, epsilon)
augment_failure: 30            # failure windows appear 30x in the training split (paper)
augment_success: 4             # non-failure windows appear 4x (paper)
symmetry: d4                   # copies also rotated/mirrored by the square 4-cup gripper's symmetries
# Suction-loss rule on the raw pressure samples (see the label.py docstring).
detector:
  p_atm_kpa: 101.325           # ambient pressure (a lab sets its own)
  baseline_s: 0.1              # p_hold and the noise sigma from the last 0.1 s before the motion
  median_samples: 3            # running median against single-sample spikes
  min_vacuum_kpa: 5.0          # less resting vacuum than this: no grasp, lift skipped
  lost_fraction: 0.5           # lost = half the resting vacuum gone from some time to the end ...
  confirm_s: 0.05              # ... for at least 50 ms (irreversible: a held grasp recovers)
  onset_fraction: 0.95         # loss time: where 95 % of the final pressure rise is done (cups vented)
  k_sigma: 8.0                 # ... but never below 8 sigma of the sensor noise
