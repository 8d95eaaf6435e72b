# Every path of the pipeline, relative to the repository root.
raw: data/raw
collect_table: data/collect/lifts.csv
interim: data/interim
processed: data/processed
models: data/models
analytic: data/models/analytic
plans: data/plans
evaluation: data/evaluation
problems: conf/problem/files
results: results
