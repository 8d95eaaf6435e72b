# Root of the Hydra composition. DVC composes this into params.yaml on every `dvc exp run`
# (.dvc/config: hydra.enabled). `dvc repro` reads the committed params.yaml.
defaults:
  - paths: default
  - robot: ur5
  - gripper: four_cup
  - object: steel_block
  # one virtual cell per regime (experiment.regimes runs them; conf/cell/<name>.yaml each)
  - cell@cells.paper: paper
  - cell@cells.strong: strong
  - collect: boundary_search
  - ingest: default
  - label: default
  - model: mlp
  - planner: default
  - warmstart: default
  - problem: paper
  - media: default
  - ray: default
  - hardware: ur
  - experiment: paper
  - _self_

seed: 20230601
