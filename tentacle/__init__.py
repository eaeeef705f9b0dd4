"""tentacle: the command line on top of ik, env, planner and driver."""

__version__ = "0.1.0"
