# IMO A.424 speed-change check with the corrector left behind: settled at 20 kn on 000 deg at
# 60 N for five hours, a rapid alteration of speed of 20 kn (to a stop in two minutes), then two
# hours stopped. The crew entered 20 kn and 60 N in the manual corrector and did not re-enter
# the speed after the stop, so the output keeps -alpha*(20 kn), about -2.6 deg, and `gyrocompass
# report` FAILS error_after_speed_change (limit 2 deg). The same run with the automatic corrector
# is config/imo_speed_change_auto.yaml.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 1.0
    seed: 2005
    start:
      latitude_deg: 60.0
      heading_deg: 0.0
      speed_kn: 20.0
    corrector:
      mode: manual
      speed_kn: 20.0
      latitude_deg: 60.0
    noise:
      heading_stddev_deg: 0.05
      bias_stddev_deg: 0.05
      bias_correlation_time_s: 3600.0
      quantization_deg: 0.1
    maneuvers:
      kinds: [cruise, accelerate, cruise]
      durations_s: [18000.0, 120.0, 7200.0]
      turn_rates_dps: [0.0, 0.0, 0.0]
      speeds_kn: [20.0, 0.0, 0.0]
