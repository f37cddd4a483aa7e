# Follow a recorded voyage: gyrocompass run config/follow_track.yaml --track VOYAGE --out BAG
# The start, the motion and the run's length come from the track; the compass is switched
# on settled (initial_azimuth_error_deg 0). smoothing_time_s 10 smooths a GNSS receiver's
# noisy speed and course (README, "Replay a voyage"); 0 interpolates exact input.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 10.0
    seed: 11
    motion:
      source: track
      smoothing_time_s: 10.0
