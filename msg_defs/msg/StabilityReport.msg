# Stability of the gyrohorizon-compass on the segment in progress.
# Frozen-time analysis: Koshlyakov (1962) eqs. (2.2)-(2.3). Periodic (turn) analysis: Floquet
# theory of eqs. (1.7) and the averaged solution (4.4)-(4.7). Nonlinear-model fields: Bashirov (1983).
# Fields that do not apply are NaN.

std_msgs/Header header               # stamp: simulation time of the latest input; frame_id: as the state's
string model                         # the model analysed
uint32 segment_index                 # 0-based segment index
string segment_kind                  # "cruise", "turn" or "accelerate"

float64 omega                        # rad/s, Omega at the latest input
float64 schuler_frequency            # rad/s, nu = sqrt(g / R)
float64 margin                       # rad/s, nu - |Omega| (min over the segment for a turn)
float64 max_omega_ratio              # 1, max over the segment of |Omega(t)| / nu

bool frozen_stable                   # all Hurwitz determinants of (2.2) positive at every instant of the segment
float64[4] hurwitz                   # Hurwitz determinants Delta1..Delta4 of (2.2), at the latest Omega
float64[4] roots_real                # 1/s, real parts of the roots of (2.2)
float64[4] roots_imag                # rad/s, imaginary parts of the roots of (2.2)
float64 decay_time_constant_s        # s, 1 / (slowest decay rate); inf if not decaying
float64 damped_period_s              # s, 2 pi / (imaginary part of the slowest root)

bool periodic                        # a turn (periodic Omega(t)) is being analysed
float64 period_s                     # s, period T = 2 pi / |rate of turn| of Omega(t)
float64[4] floquet_multipliers_abs   # 1, moduli of the eigenvalues of the monodromy matrix over T
float64[4] floquet_exponents_real    # 1/s, real parts of the Floquet exponents, log(multiplier) / T
float64[4] floquet_exponents_imag    # rad/s, imaginary parts of the Floquet exponents (defined modulo 2 pi / T)
float64[4] averaged_exponents_real   # 1/s, real parts of the exponents predicted by averaging
float64[4] averaged_exponents_imag   # rad/s, imaginary parts of the exponents predicted by averaging
float64 averaging_error              # 1/s, max deviation of the averaged from the computed exponents (real parts)

bool stable                          # overall verdict: periodic verdict for a turn, frozen-time verdict otherwise

float64 predicted_decay_rate         # 1/s, slowest decay rate predicted for this segment
float64 predicted_period_s           # s, oscillation period predicted for this segment
float64 measured_decay_rate          # 1/s, decay rate estimated from the state stream; NaN until there is enough data
float64 measured_period_s            # s, oscillation period estimated from the state stream; NaN until there is enough data

float64 angular_momentum             # kg m^2/s, h = C (rotor spin rate), Bashirov
float64 pendulosity                  # N m, G = M g l, Bashirov
float64 slow_period_numerical_s      # s, slow-motion period measured from the simulated trace
float64 slow_period_quadrature_s     # s, slow-motion period by quadrature, Bashirov eq. (5.1)
float64 slow_period_closed_form_s    # s, slow-motion period in closed form, Bashirov eqs. (5.19)-(5.20)
float64 nutation_frequency           # rad/s, omega2(n), Bashirov eq. (4.12)
float64 slow_frequency               # rad/s, omega1, Bashirov eq. (4.5)
float64 equilibrium_tilt_plus        # 1, n+ of Bashirov eq. (5.4)
float64 equilibrium_tilt_minus       # 1, n- of Bashirov eq. (5.4)
string slow_motion_case              # "oscillation", "separatrix" or "rotation" (Bashirov Figs. 4-6)
