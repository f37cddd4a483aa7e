description: >-
  Monte Carlo of the ISO 22090-1 settle point error over 200 noise seeds: the settling
  scenario run 200 times, its published heading judged as an observer reads it.
base: ../iso22090_settling.yaml
compute:
  stability: true
  report: true
  heading: published
samples: 200
axes:
  - parameter: seed
    random: {distribution: integers, low: 0, high: 1000000000, seed: 22090}
