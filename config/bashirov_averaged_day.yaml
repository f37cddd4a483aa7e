# The averaged nonlinear model, Bashirov (1983) eqs. (4.8)-(4.12): a day of slow swings
# from 120 deg off the meridian at 30 N, cheap enough for long runs.
/**/gyrocompass_node:
  ros__parameters:
    model: bashirov_averaged
    publish_rate_hz: 1.0
    duration_s: 86400.0
    start:
      latitude_deg: 30.0
    gyro:
      initial_azimuth_error_deg: 120.0
