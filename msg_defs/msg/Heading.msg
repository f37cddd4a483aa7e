# Indicated heading of the simulated gyrocompass.

uint8 SETTLING=0  # the heading error is still decaying after switch-on or a manoeuvre
uint8 SETTLED=1   # the heading error stays within the settle band
uint8 UNSTABLE=2  # the model is unstable (Omega > nu, or a diverging state)

std_msgs/Header header  # stamp: simulation time; frame_id: the compass frame (x forward, y left, z up)
float64 heading         # rad, indicated true heading: 0 = true north, clockwise positive, in [0, 2*pi)
float64 variance        # rad^2, variance of heading from the noise model
float64 rate_of_turn    # rad/s, rate of change of the indicated heading, positive = starboard (clockwise seen from above)
uint8 status            # one of SETTLING, SETTLED, UNSTABLE
