"""
Contamination-safe survey of a floor area (no ROS): the plan, its parameters and the check.

:mod:`config` holds the ``survey`` parameters, :mod:`planner` turns them into segments for
the controller's path following, and :mod:`verifier` checks any recorded run, sharing no
code with the planner.
"""
