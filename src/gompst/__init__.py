"""GOMP-ST: learned suction-grasp constraints and time-optimal suction-transport planning."""

__version__ = "0.1.0"
