# The headline experiment (issue 6, re-run for issues 12 and 24): every goal-selection
# strategy in planner.STRATEGIES ("all": the numeric baseline, and "approach" once it is
# registered) x RRTConnect, BITstar, PRM and AORRTC x five scene families x 20 seeds,
# EVERY target of each scene (generated with 5 mm / 3 degree margins and a witness path
# each, so every problem is known to be solvable), one repeat, first solution (optimising
# planners stop at their first exact path, by an infinite cost threshold, so all are timed
# the same way; a solve over its budget is 'overran', never solved).
# Run it at two budgets to show how success grows with time. The scenes are generated
# once into the shared scene_cache below (kept in git: their witnesses certify the
# problems); the outputs keep runs.csv.gz, summary.md and the plots in git:
#   tentacle bench benchmarks/configs/headline.yaml --time-limit 0.1 -o benchmarks/results/headline-0.1s --force -j 2
#   tentacle bench benchmarks/configs/headline.yaml --time-limit 0.5 -o benchmarks/results/headline-0.5s --force -j 2
#   python -m tentacle.benchmarks.headline_compare benchmarks/results/headline-0.1s benchmarks/results/headline-0.5s
# The OMPL logs and Planner Arena database of a kept folder are regenerated from its
# runs.csv.gz (the same command with --report-only). --seeds N runs the first N seeds.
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
scene_cache: benchmarks/results/headline-scenes
archive: true
