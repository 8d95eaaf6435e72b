# Every path of the pipeline, relative to the repository root. "{regime}" stands for the regime's
# name (experiment.regimes): each regime has its own data and results folders, filled in when a
# stage loads its parameters (gompst.config.regime_view); dvc.yaml spells the same folders with
# ${item} (tests/test_dvc_paths.py checks that the two agree).
raw: data/{regime}/raw
collect_table: data/{regime}/collect/lifts.csv
interim: data/{regime}/interim
processed: data/{regime}/processed
models: data/{regime}/models
analytic: data/{regime}/models/analytic
plans: data/{regime}/plans
evaluation: data/{regime}/evaluation
media: data/{regime}/media
warmstart: data/{regime}/warmstart
results: results/{regime}
# shared by every regime
problems: conf/problem/files
results_root: results
regime_map: data/regime_map
