# The headline experiment of issue 6: every goal-selection strategy (numeric baseline
# included) x RRTConnect, BITstar, PRM and AORRTC x five scene families x 20 seeds, the first
# target of each scene, one repeat, 0.5 s per solve, first solution (optimising planners
# stop at their first exact path so all three planners are timed the same way).
# Budgeted for a 2-core machine (2400 runs); reproduce with
#   tentacle bench benchmarks/configs/headline.yaml -o benchmarks/results/headline
# AORRTC's zero-length "exact" paths in this OMPL build are repaired by the planner
# (the start is put back and the path re-checked), so it is included.
name: headline
seed: 2024
time_limit_s: 0.5
repeats: 1
targets: first
scenes:
  families: [shelf, pipes, cavity, occluded, clutter]
  seeds: {start: 0, count: 20}
planners: [RRTConnect, BITstar, PRM, AORRTC]
strategies: all
settings: {stop_at_first_solution: true}
clearance_samples: 5
timeout: {factor: 4, slack_s: 20}
experiment_per: family
output: benchmarks/results/headline
