# The settling test of ISO 22090-1 (3.10-3.11) and IMO A.424 (4.1): a moored ship at 45 N,
# the compass switched on 10 deg off its equilibrium. It settles (three readings 30 min apart
# within 0.7 deg) after about 3.6 h; the settle point is then the mean of ten readings at
# 20 min intervals, so the run lasts 10 h, published at 0.2 Hz. The noise (white, a
# Gauss-Markov bias, 0.1 deg quantisation) is what a Monte Carlo over seeds spreads.
/**/gyrocompass_node:
  ros__parameters:
    model: koshlyakov
    publish_rate_hz: 0.2
    duration_s: 36000.0
    seed: 1
    start:
      latitude_deg: 45.0
      longitude_deg: 10.0
      heading_deg: 0.0
      speed_kn: 0.0
    gyro:
      damping_b1: 2.5e-4
      damping_b2: 2.5e-4
      initial_azimuth_error_deg: 10.0
    noise:
      heading_stddev_deg: 0.05
      bias_stddev_deg: 0.1
      bias_correlation_time_s: 1800.0
      quantization_deg: 0.1
