description: >-
  The stability map of turns: a full circle (or more) after ten minutes on a southerly
  course, latitude 0-85 deg x rate of turn 0.25-5 deg/s, at 10, 20 and 30 kn. Where
  max |Omega|/nu > 1 the frozen-time criterion (Koshlyakov 2.3) fails; the Floquet
  verdict of the turn says whether the compass is stable all the same.
base: ../port_circulation_1dps.yaml
set:
  duration_s: 2040.0
  maneuvers.durations_s: [600.0, 1440.0]   # one full circle at the slowest rate
compute:
  stability: true
axes:
  - parameter: start.latitude_deg
    range: {start: 0.0, stop: 85.0, step: 2.5}
  - parameter: maneuvers.turn_rates_dps[1]
    range: {start: 0.25, stop: 5.0, step: 0.25}
  - parameters: [start.speed_kn, 'maneuvers.speeds_kn[*]']
    values: [10.0, 20.0, 30.0]
