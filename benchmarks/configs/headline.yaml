# The headline experiment of issue 6: every goal-selection strategy (numeric baseline
# included) x RRTConnect, BITstar and PRM x five scene families x 20 seeds, the first
# target of each scene, one repeat, 0.5 s per solve, first solution (optimising planners
# stop at their first exact path so all three planners are timed the same way).
# Budgeted for a 2-core machine (about 1800 runs); reproduce with
#   tentacle bench benchmarks/configs/headline.yaml -o benchmarks/results/headline
# AORRTC is left out: in this OMPL build it reports zero-length "exact" paths.
name: headline
seed: 2024
time_limit_s: 0.5
repeats: 1
targets: first
scenes:
  families: [shelf, pipes, cavity, occluded, clutter]
  seeds: {start: 0, count: 20}
planners: [RRTConnect, BITstar, PRM]
strategies: all
settings: {stop_at_first_solution: true}
clearance_samples: 5
timeout: {factor: 4, slack_s: 20}
experiment_per: family
output: benchmarks/results/headline
