# Motion of the ship carrying the gyrocompass, on a spherical Earth.

std_msgs/Header header   # stamp: simulation time; frame_id: the world frame ("earth")
uint64 sequence          # 0-based count of samples since the start of the run
float64 latitude         # rad, north positive
float64 longitude        # rad, east positive, wrapped to (-pi, pi]
float64 heading          # rad, true heading (course over ground), 0 = north, clockwise, in [0, 2*pi)
float64 speed            # m/s, speed over ground
float64 v_north          # m/s, northward velocity
float64 v_east           # m/s, eastward velocity
float64 rate_of_turn     # rad/s, positive = starboard (clockwise seen from above)
float64 acceleration     # m/s^2, rate of change of speed along track
uint32 segment_index     # 0-based index of the manoeuvre segment in progress
string segment_kind      # "cruise", "turn" or "accelerate"
float64 segment_time     # s, time since the segment started
float64 segment_duration # s, length of the segment in progress; inf for the cruise after the last manoeuvre
