# The headline experiment (issue 6, re-run for issue 12): every goal-selection strategy
# (numeric baseline included) x RRTConnect, BITstar, PRM and AORRTC x five scene families
# x 20 seeds, EVERY target of each scene (generated with 5 mm / 3 degree margins and a
# witness path each, so every problem is known to be solvable), one repeat, first solution
# (optimising planners stop at their first exact path so all are timed the same way).
# Run it at two budgets to show how success grows with time (scenes are generated once
# and cached in the output's scenes/ folder; copy it to reuse them):
#   tentacle bench benchmarks/configs/headline.yaml --time-limit 0.1 -o benchmarks/results/headline-0.1s
#   tentacle bench benchmarks/configs/headline.yaml --time-limit 0.5 -o benchmarks/results/headline-0.5s
# (--seeds N runs the first N seeds when the clock is short.)
name: headline
seed: 2024
time_limit_s: 0.5
repeats: 1
targets: all
scenes:
  families: [shelf, pipes, cavity, occluded, clutter]
  seeds: {start: 0, count: 20}
planners: [RRTConnect, BITstar, PRM, AORRTC]
strategies: all
settings: {stop_at_first_solution: true}
clearance_samples: 5
timeout: {factor: 4, slack_s: 20}
experiment_per: family
output: benchmarks/results/headline-0.5s
