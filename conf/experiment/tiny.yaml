# @package _global_
# A few-minute version of the whole chain, run end to end in CI.
experiment_name: tiny
