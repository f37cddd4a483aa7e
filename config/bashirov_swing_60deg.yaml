# The nonlinear gimbaled gyrocompass of Bashirov (1983), moored at 45 N, switched on 60 deg
# off the meridian: an undamped slow swing (about 90 min at this amplitude, longer than
# the 84 min of small swings) with nutation riding on it. The full equations (2.4).
/**/gyrocompass_node:
  ros__parameters:
    model: bashirov
    publish_rate_hz: 10.0
    duration_s: 6000.0
    start:
      latitude_deg: 45.0
    gyro:
      initial_azimuth_error_deg: 60.0
    bashirov:
      nutation: excited
