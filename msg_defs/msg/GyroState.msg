# Full state of the gyrocompass model, with the quantities it is built from.
# Koshlyakov (1962) eqs. (1.3)-(1.7) for model "koshlyakov"; Bashirov (1983) eqs. (1.4), (2.3)
# for the models "bashirov" and "bashirov_averaged". Fields a model does not have are NaN.

std_msgs/Header header     # stamp: simulation time; frame_id: the compass frame
uint64 sequence            # 0-based count of samples since the start of the run; a gap means a lost message
string model               # "koshlyakov", "bashirov" or "bashirov_averaged"

float64 true_heading       # rad, the ship's true heading, 0 = north, clockwise, in [0, 2*pi)
float64 indicated_heading  # rad, the compass reading, 0 = north, clockwise, in [0, 2*pi)
float64 heading_error      # rad, indicated - true, wrapped to (-pi, pi]; positive = reads high
float64 speed_deviation    # rad, alpha* of Koshlyakov eq. (1.5), the steady error for the present motion
float64 alpha              # rad, azimuth deviation that adds to the heading, heading = true + speed_deviation + alpha (koshlyakov: alpha1/V from the equilibrium; bashirov: spin-axis azimuth from the meridian, positive west, Bashirov's alpha)
float64 beta               # rad, tilt of the sensitive element about its east axis (koshlyakov: P/g; bashirov: spin-axis elevation)
float64 gamma              # rad, tilt of the sensitive element about its north axis (koshlyakov: Q/g)
float64 alpha1             # m/s, Koshlyakov eq. (1.3): alpha1 = V * alpha
float64 delta1             # m/s, Koshlyakov eq. (1.3): delta1 = (2 B sin(eps0) g / (P l)) * delta
float64 eastward_speed     # m/s, V = R U cos(phi) + v_E, the eastward speed in inertial space, Koshlyakov (1.5)
float64 omega              # rad/s, Omega = U sin(phi) + (v_E / R) tan(phi) + d(alpha*)/dt, Koshlyakov (1.5)
float64 schuler_frequency  # rad/s, nu = sqrt(g / R)
float64 damping_b1         # 1/s, Koshlyakov eq. (1.7)
float64 damping_b2         # 1/s, Koshlyakov eq. (1.7)

float64 alpha_rate         # rad/s, d(alpha)/dt
float64 beta_rate          # rad/s, d(beta)/dt
float64 p_alpha            # kg m^2/s, momentum conjugate to alpha, Bashirov eq. (2.3)
float64 p_beta             # kg m^2/s, momentum conjugate to beta, Bashirov eq. (2.3)
float64 hamiltonian        # J, value of the Hamiltonian, Bashirov eq. (2.3)

# The speed and latitude corrector between the sensitive element and every output: the heading,
# imu and NMEA outputs carry indicated_heading - correction (with the heading noise).
uint8 CORRECTOR_NONE = 0     # no correction: the raw indicated heading is published
uint8 CORRECTOR_MANUAL = 1   # speed and latitude entered by the crew
uint8 CORRECTOR_AUTO = 2     # speed from the ship's log, latitude from GNSS
uint8 corrector_mode         # one of the CORRECTOR_* constants
float64 corrector_speed      # m/s, the speed the correction was computed from (NaN in mode none)
float64 corrector_latitude   # rad, the latitude the correction was computed from (NaN in mode none)
float64 correction           # rad, alpha* of Koshlyakov eq. (1.5) on the corrector's speed, course and latitude
float64 corrected_heading    # rad, indicated_heading - correction, 0 = north, clockwise, in [0, 2*pi)
float64 residual_error       # rad, corrected_heading - true_heading, wrapped to (-pi, pi]

# Where the motion the model follows comes from, and whether it is current.
uint8 MOTION_OWN = 0       # the node's own: the parameter file's manoeuvres, or a track file
uint8 MOTION_LIVE = 1      # live input (motion.source ros or nmea), current
uint8 MOTION_HOLDING = 2   # live input stale for motion.timeout_s: the last motion is held
uint8 motion_input         # one of the MOTION_* constants
