# Seconds of work: two families, two seeds, three planners (one optimising with the goal
# region, one with fixed goal states), three strategies.
# tentacle bench benchmarks/configs/smoke.yaml -o /tmp/bench-smoke
name: smoke
seed: 7
time_limit_s: 0.2
repeats: 1
targets: first
scenes:
  families: [pipes, occluded]
  seeds: [0, 1]
planners:
  - RRTConnect
  - {name: BITstar, params: {rewire_factor: 1.1}}
  - AORRTC
strategies: [nearest, all-ranges, numeric]
settings: {stop_at_first_solution: true, simplify_time_s: 0.05, numeric_attempts: 20}
clearance_samples: 4
timeout: {factor: 4, slack_s: 20}
output: bench-smoke
