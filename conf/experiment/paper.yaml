# @package _global_
# Paper scale: the default experiment, what `dvc repro` regenerates.
experiment_name: paper
