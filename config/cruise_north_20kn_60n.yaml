# Constant velocity due north at 20 kn at 60 N: the sensitive element's steady error is the
# speed deviation alpha* = v_N / (R U cos(phi) + v_E) of Koshlyakov (1.5), about +2.5 deg
# (GyroState.heading_error); the automatic corrector takes it out of the outputs.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 10.0
    duration_s: 14400.0
    seed: 2
    start:
      latitude_deg: 60.0
      heading_deg: 0.0
      speed_kn: 20.0
    gyro:
      initial_azimuth_error_deg: 2.0
