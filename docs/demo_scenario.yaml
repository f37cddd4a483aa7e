# The scenario of docs/demo_plot.png: config/turn_180_then_speed_change.yaml with the compass
# switched on 5 deg off its equilibrium, so that the picture shows the damped swing and its
# predicted envelope as well as the manoeuvres. Reproduce it with
#   gyrocompass run docs/demo_scenario.yaml --out demo
#   gyrocompass plot demo -o docs/demo_plot.png
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 10.0
    seed: 5
    start:
      latitude_deg: 55.0
      heading_deg: 0.0
      speed_kn: 20.0
    gyro:
      initial_azimuth_error_deg: 5.0
    maneuvers:
      kinds: [cruise, turn, cruise, accelerate, cruise]
      durations_s: [3600.0, 180.0, 3600.0, 120.0, 3600.0]
      turn_rates_dps: [0.0, 1.0, 0.0, 0.0, 0.0]
      speeds_kn: [20.0, 20.0, 20.0, 10.0, 10.0]
