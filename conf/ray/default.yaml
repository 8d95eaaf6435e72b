# The Ray backend of every batch (collect, plan, plan_grid, evaluate, cell_targets, the regime
# map's levels), used when experiment.backend is `ray` (docs/scaling.md). Like the number of
# workers, these settings never change a stage's outputs.
address: auto        # auto: the cluster `ray start` runs on this machine (or $RAY_ADDRESS); or host:port of a head node
max_workers: null    # actors, one CPU each; null: one per CPU of the cluster
max_retries: 1       # re-runs of a case whose worker died, before it becomes an error row
runtime_env: {}      # passed to ray.init (e.g. {pip: [...]} or {env_vars: {...}}); {}: the nodes' own environment
