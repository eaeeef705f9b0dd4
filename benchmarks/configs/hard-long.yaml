# Follow-up to the headline: are shelf and cavity hard or just slow? The same first
# targets (seeds 0-4), RRTConnect, every strategy, ten times the time limit (5 s).
#   tentacle bench benchmarks/configs/hard-long.yaml -o benchmarks/results/hard-long --force
name: hard-long
seed: 2024
time_limit_s: 5.0
targets: first
scenes:
  families: [shelf, cavity]
  seeds: {start: 0, count: 5}
planners: [RRTConnect]
strategies: all
settings: {stop_at_first_solution: true}
clearance_samples: 5
timeout: {factor: 3, slack_s: 20}
output: benchmarks/results/hard-long
scene_cache: benchmarks/results/headline-scenes  # the same scenes as the headline's
archive: true
