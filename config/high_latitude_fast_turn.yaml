# Where the two stability verdicts differ: circulations at 3 deg/s, 20 kn, 70 N, entered
# from a southerly course. Omega(t) reaches about 3 nu, so the frozen-time criterion
# Omega < nu (Koshlyakov 2.3) fails for part of every circle, yet the Floquet multipliers
# of the periodic system all lie inside the unit circle: the compass stays stable, as
# averaging (4.4)-(4.6) predicts. stability_node reports WARN.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 10.0
    duration_s: 3600.0
    start:
      latitude_deg: 70.0
      heading_deg: 180.0
      speed_kn: 20.0
    gyro:
      initial_azimuth_error_deg: 3.0
    maneuvers:
      kinds: [cruise, turn]
      durations_s: [600.0, 1200.0]
      turn_rates_dps: [0.0, 3.0]
      speeds_kn: [20.0, 20.0]
