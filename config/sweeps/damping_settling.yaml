description: >-
  Damping against settling time: b1 = b2 over a decade, 1e-4 to 1e-3 1/s (log-spaced),
  on the ISO 22090-1 settling scenario, each damping run with the same 5 noise seeds.
base: ../iso22090_settling.yaml
compute:
  stability: true
  report: true
  heading: published
samples: 5
axes:
  - parameters: [gyro.damping_b1, gyro.damping_b2]
    range: {start: 1.0e-4, stop: 1.0e-3, num: 21, scale: log}
  - parameter: seed
    random: {distribution: integers, low: 0, high: 1000000000, seed: 424}
