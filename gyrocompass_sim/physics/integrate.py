"""Compiled integrators for the gyrocompass of Bashirov (1983), eqs. (2.4), (4.9)-(4.10), with a pure-numpy fallback.

One source, two ways to run it:

- the right-hand sides and the Hamiltonian are written with numpy ufuncs on scalars
  (``np.sin``, ``np.cos``) and decorated with ``register_jitable``; numba compiles them
  into the integrator, and plain Python evaluates them on scalars or, vectorised, on
  whole arrays (that is how :mod:`.bashirov` computes the Hamiltonian of a trace);
- :func:`_dop853_advance` is the Dormand-Prince 8(5,3) method with its 7th-order dense
  output (Hairer, Norsett, Wanner, "Solving ODEs I", sec. II.10, code DOP853; the step
  control is scipy's ``DOP853``: safety 0.9, factor in [0.2, 10], exponent -1/8).
  ``njit(cache=True)`` of it is the compiled integrator; the undecorated function is the
  fallback, running the same algorithm, operation by operation.

The right-hand sides live here, beside the integrator, and not in :mod:`.bashirov`:
numba's on-disk cache is keyed on the file of the compiled function only, so a formula
edited in another module would leave a stale compiled integrator behind.

State vectors (all SI, angles in rad, Bashirov's sign convention: alpha positive from
north towards west, i.e. counter-clockwise seen from above, see :mod:`.bashirov`):

- full model (2.4): ``y = (alpha, beta, p_alpha, p_beta)``;
- averaged model (4.9)-(4.10): ``y = (phi1, n, theta)``, theta the nutation phase
  int omega2(n) dt of (4.12).

Parameter vectors: :data:`FULL_PARAMETERS` and :data:`AVERAGED_PARAMETERS` name the slots.
The systems are autonomous (base fixed to the rotating Earth), so no time argument.
"""

import math

import numpy as np

try:
    from numba import literal_unroll, njit
    from numba.extending import register_jitable

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

    def register_jitable(func):  # type: ignore[no-redef]
        return func

    def literal_unroll(container):  # type: ignore[misc]
        return container


MODEL_FULL = 0
MODEL_AVERAGED = 1

FULL_PARAMETERS = ('h', 'C', 'I1', 'I2', 'I3', 'A1', 'A2', 'A3', 'G', 'u2', 'u3')
"""Slots of the full model's parameter vector: h = p_gamma (kg m^2/s), C, I1..I3, A1..A3
(kg m^2), G = M g l (N m), u2 = U cos(lat), u3 = U sin(lat) (rad/s)."""

AVERAGED_PARAMETERS = ('h', 'I1', 'I2', 'I3', 'A3', 'G', 'u2', 'u3', 'N')
"""Slots of the averaged model's parameter vector; N = alpha_0(n)^2 cos(n) sqrt(B(n)) is the
adiabatic invariant of the nutation (kg^0.5 m rad^2), constant by (4.12)."""

STATUS_OK = 0
STATUS_STEP_TOO_SMALL = 1
STATUS_TOO_MANY_STEPS = 2
STATUS_BEFORE_DENSE_INTERVAL = 3
STATUS_NOT_FINITE = 4
STATUS_MESSAGES = {
    STATUS_STEP_TOO_SMALL: 'the step size fell below the floating-point resolution of t',
    STATUS_TOO_MANY_STEPS: 'the step limit was reached',
    STATUS_BEFORE_DENSE_INTERVAL: 'a requested time lies before the last step (cannot go back)',
    STATUS_NOT_FINITE: 'the state became non-finite',
}


# --------------------------------------------------------------------------------------
# Bashirov (1983): the full equations in Hamiltonian form.
# --------------------------------------------------------------------------------------

@register_jitable
def _full_terms(alpha, beta, par):
    """(h, C, I1, I2, I3, A1, A2, A3, G, u2, u3) of :data:`FULL_PARAMETERS`, then sin and cos of
    alpha and of beta: what both (2.3) and (2.4) start from."""
    return (par[0], par[1], par[2], par[3], par[4], par[5], par[6], par[7], par[8], par[9], par[10],
            np.sin(alpha), np.cos(alpha), np.sin(beta), np.cos(beta))


@register_jitable
def hamiltonian_full(alpha, beta, p_alpha, p_beta, par):
    """Hamiltonian H of Bashirov (1983), eq. (2.3), J.

    p_gamma = h is held constant, so the constant h^2 / (2C) is part of H, as in (2.3).

    Args:
        alpha, beta: rad, scalars or arrays of one shape.
        p_alpha, p_beta: kg m^2/s, scalars or arrays of that shape.
        par: the parameter vector, as :data:`FULL_PARAMETERS`.
    """
    h, C, I1, I2, I3, A1, A2, A3, G, u2, u3, sa, ca, s, c = _full_terms(alpha, beta, par)
    B = A3 + I2 * s * s + I3 * c * c
    Bp = 2.0 * (I2 - I3) * s * c
    w = p_alpha - h * s
    D = 0.5 * ((I2 * c * c + I3 * s * s) * ca * ca + A1 * sa * sa + A2 * ca * ca
               - 0.25 * Bp * Bp / B * ca * ca)
    return (w * w / (2.0 * B) + p_beta * p_beta / (2.0 * I1) + h * h / (2.0 * C)
            - G * c - p_alpha * u3 - p_beta * u2 * sa - h * u2 * ca * c
            - 0.5 * Bp / B * u2 * ca * w - D * u2 * u2)


@register_jitable
def eom_full(alpha, beta, p_alpha, p_beta, par):
    """Right-hand side of Bashirov (1983), eq. (2.4), with H of (2.3) and p_gamma = h.

    Returns (d alpha/dt, d beta/dt, d p_alpha/dt, d p_beta/dt) in rad/s and N m, each of
    the shape of the arguments. The derivatives of (2.3) are written out by hand; the
    tests check them against finite differences of :func:`hamiltonian_full` and against
    the Lagrangian form (1.4).
    """
    h, _, I1, I2, I3, A1, A2, A3, G, u2, u3, sa, ca, s, c = _full_terms(alpha, beta, par)
    d = I2 - I3
    iB = 1.0 / (A3 + I2 * s * s + I3 * c * c)
    Bp = 2.0 * d * s * c                      # dB/dbeta
    Bpp = 2.0 * d * (c * c - s * s)           # d2B/dbeta2
    w = p_alpha - h * s
    Bp_iB = Bp * iB
    dalpha = w * iB - u3 - 0.5 * Bp_iB * u2 * ca           # (2.2)
    dbeta = p_beta / I1 - u2 * sa                          # (2.2)
    dD_dalpha = sa * ca * (A1 - A2 - (I2 * c * c + I3 * s * s) + 0.25 * Bp * Bp_iB)
    dH_dalpha = (-p_beta * u2 * ca + h * u2 * sa * c + 0.5 * Bp_iB * u2 * sa * w
                 - u2 * u2 * dD_dalpha)
    dD_dbeta = 0.5 * ca * ca * (-Bp - 0.25 * (2.0 * Bp * Bpp * iB - Bp * Bp_iB * Bp_iB))
    dH_dbeta = (-w * h * c * iB - 0.5 * w * w * Bp_iB * iB + G * s + h * u2 * ca * s
                - 0.5 * u2 * ca * ((Bpp * iB - Bp_iB * Bp_iB) * w - Bp_iB * h * c)
                - u2 * u2 * dD_dbeta)
    return dalpha, dbeta, -dH_dalpha, -dH_dbeta


# --------------------------------------------------------------------------------------
# Bashirov (1983): the averaged evolution (4.9)-(4.10) and the nutation phase of (4.12).
# --------------------------------------------------------------------------------------

@register_jitable
def eom_averaged(phi1, n, par):
    """Right-hand side of Bashirov (1983), eqs. (4.9), (4.10) and the phase of (4.12), per s.

    (4.9)-(4.10) are in the time tau = t p_gamma / C; multiplied by h / C they read
      dn/dt    = -u2 sin(phi1)
      dphi1/dt = u2 cos(phi1) tan(n) - u3 + [G - h1(n) (A3 + I2) / B(n)] tan(n) / h
      dtheta/dt = omega2(n) = h cos(n) / sqrt(I1 B(n))                       (4.12)
    with the nutation term of (4.8) in N m, h1(n) = N h^2 / (2 I1 sqrt(B(n))), N the
    adiabatic invariant of :data:`AVERAGED_PARAMETERS`. Returns (dphi1/dt, dn/dt,
    dtheta/dt) in rad/s.
    """
    h = par[0]
    I1 = par[1]
    I2 = par[2]
    I3 = par[3]
    A3 = par[4]
    G = par[5]
    u2 = par[6]
    u3 = par[7]
    N = par[8]
    s = np.sin(n)
    c = np.cos(n)
    B = A3 + I2 * s * s + I3 * c * c
    sqrtB = np.sqrt(B)
    g_eff = G - N * h * h * (A3 + I2) / (2.0 * I1 * sqrtB * B)
    tn = s / c
    dphi1 = u2 * np.cos(phi1) * tn - u3 + g_eff * tn / h
    dn = -u2 * np.sin(phi1)
    dtheta = h * c / (np.sqrt(I1) * sqrtB)
    return dphi1, dn, dtheta


@register_jitable
def _rhs(model, y, par, out):
    if model == MODEL_FULL:
        a, b, c, d = eom_full(y[0], y[1], y[2], y[3], par)
        out[0] = a
        out[1] = b
        out[2] = c
        out[3] = d
    else:
        a, b, c = eom_averaged(y[0], y[1], par)
        out[0] = a
        out[1] = b
        out[2] = c


# --------------------------------------------------------------------------------------
# Dormand-Prince 8(5,3) with dense output (coefficients of Hairer's dop853.f).
# --------------------------------------------------------------------------------------

# Nonzero entries of the Runge-Kutta matrix, row by row (rows 13-15: dense output stages).
_A_ROWS = (
    (),
    ((0, 5.26001519587677318785587544488e-2),),
    ((0, 1.97250569845378994544595329183e-2), (1, 5.91751709536136983633785987549e-2)),
    ((0, 2.95875854768068491816892993775e-2), (2, 8.87627564304205475450678981324e-2)),
    ((0, 2.41365134159266685502369798665e-1), (2, -8.84549479328286085344864962717e-1),
     (3, 9.24834003261792003115737966543e-1)),
    ((0, 3.7037037037037037037037037037e-2), (3, 1.70828608729473871279604482173e-1),
     (4, 1.25467687566822425016691814123e-1)),
    ((0, 3.7109375e-2), (3, 1.70252211019544039314978060272e-1),
     (4, 6.02165389804559606850219397283e-2), (5, -1.7578125e-2)),
    ((0, 3.70920001185047927108779319836e-2), (3, 1.70383925712239993810214054705e-1),
     (4, 1.07262030446373284651809199168e-1), (5, -1.53194377486244017527936158236e-2),
     (6, 8.27378916381402288758473766002e-3)),
    ((0, 6.24110958716075717114429577812e-1), (3, -3.36089262944694129406857109825),
     (4, -8.68219346841726006818189891453e-1), (5, 2.75920996994467083049415600797e1),
     (6, 2.01540675504778934086186788979e1), (7, -4.34898841810699588477366255144e1)),
    ((0, 4.77662536438264365890433908527e-1), (3, -2.48811461997166764192642586468),
     (4, -5.90290826836842996371446475743e-1), (5, 2.12300514481811942347288949897e1),
     (6, 1.52792336328824235832596922938e1), (7, -3.32882109689848629194453265587e1),
     (8, -2.03312017085086261358222928593e-2)),
    ((0, -9.3714243008598732571704021658e-1), (3, 5.18637242884406370830023853209),
     (4, 1.09143734899672957818500254654), (5, -8.14978701074692612513997267357),
     (6, -1.85200656599969598641566180701e1), (7, 2.27394870993505042818970056734e1),
     (8, 2.49360555267965238987089396762), (9, -3.0467644718982195003823669022)),
    ((0, 2.27331014751653820792359768449), (3, -1.05344954667372501984066689879e1),
     (4, -2.00087205822486249909675718444), (5, -1.79589318631187989172765950534e1),
     (6, 2.79488845294199600508499808837e1), (7, -2.85899827713502369474065508674),
     (8, -8.87285693353062954433549289258), (9, 1.23605671757943030647266201528e1),
     (10, 6.43392746015763530355970484046e-1)),
    ((0, 5.42937341165687622380535766363e-2), (5, 4.45031289275240888144113950566),
     (6, 1.89151789931450038304281599044), (7, -5.8012039600105847814672114227),
     (8, 3.1116436695781989440891606237e-1), (9, -1.52160949662516078556178806805e-1),
     (10, 2.01365400804030348374776537501e-1), (11, 4.47106157277725905176885569043e-2)),
    ((0, 5.61675022830479523392909219681e-2), (6, 2.53500210216624811088794765333e-1),
     (7, -2.46239037470802489917441475441e-1), (8, -1.24191423263816360469010140626e-1),
     (9, 1.5329179827876569731206322685e-1), (10, 8.20105229563468988491666602057e-3),
     (11, 7.56789766054569976138603589584e-3), (12, -8.298e-3)),
    ((0, 3.18346481635021405060768473261e-2), (5, 2.83009096723667755288322961402e-2),
     (6, 5.35419883074385676223797384372e-2), (7, -5.49237485713909884646569340306e-2),
     (10, -1.08347328697249322858509316994e-4), (11, 3.82571090835658412954920192323e-4),
     (12, -3.40465008687404560802977114492e-4), (13, 1.41312443674632500278074618366e-1)),
    ((0, -4.28896301583791923408573538692e-1), (5, -4.69762141536116384314449447206),
     (6, 7.68342119606259904184240953878), (7, 4.06898981839711007970213554331),
     (8, 3.56727187455281109270669543021e-1), (12, -1.39902416515901462129418009734e-3),
     (13, 2.9475147891527723389556272149), (14, -9.15095847217987001081870187138)),
)
# For the kernel, the rows as tuples of constant (column, coefficient) pairs: numba's
# literal_unroll then compiles each stage as straight-line code with its coefficients
# folded in (a third faster than loops over index arrays); plain Python just iterates.
_ROWS_STEP = _A_ROWS[1:13]       # stages 1..11 and the 8th-order solution (row 12)
_ROWS_DENSE = _A_ROWS[13:16]

# The 8th-order weights are row 12 of A (the FSAL stage); the two error estimators:
_E3 = np.zeros(13)
_E5 = np.zeros(13)
for _j, _a in _A_ROWS[12]:
    _E3[_j] = _a
_E3[0] -= 0.244094488188976377952755905512
_E3[8] -= 0.733846688281611857341361741547
_E3[11] -= 0.220588235294117647058823529412e-1
_E5[[0, 5, 6, 7, 8, 9, 10, 11]] = [
    0.1312004499419488073250102996e-1, -0.1225156446376204440720569753e+1,
    -0.4957589496572501915214079952, 0.1664377182454986536961530415e+1,
    -0.3503288487499736816886487290, 0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1, -0.2235530786388629525884427845e-1]

# Dense-output coefficients (contd8), rows for the 4th..7th interpolation polynomials.
_D = np.zeros((4, 16))
_D[0, [0, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]] = [
    -0.84289382761090128651353491142e+1, 0.56671495351937776962531783590,
    -0.30689499459498916912797304727e+1, 0.23846676565120698287728149680e+1,
    0.21170345824450282767155149946e+1, -0.87139158377797299206789907490,
    0.22404374302607882758541771650e+1, 0.63157877876946881815570249290,
    -0.88990336451333310820698117400e-1, 0.18148505520854727256656404962e+2,
    -0.91946323924783554000451984436e+1, -0.44360363875948939664310572000e+1]
_D[1, [0, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]] = [
    0.10427508642579134603413151009e+2, 0.24228349177525818288430175319e+3,
    0.16520045171727028198505394887e+3, -0.37454675472269020279518312152e+3,
    -0.22113666853125306036270938578e+2, 0.77334326684722638389603898808e+1,
    -0.30674084731089398182061213626e+2, -0.93321305264302278729567221706e+1,
    0.15697238121770843886131091075e+2, -0.31139403219565177677282850411e+2,
    -0.93529243588444783865713862664e+1, 0.35816841486394083752465898540e+2]
_D[2, [0, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]] = [
    0.19985053242002433820987653617e+2, -0.38703730874935176555105901742e+3,
    -0.18917813819516756882830838328e+3, 0.52780815920542364900561016686e+3,
    -0.11573902539959630126141871134e+2, 0.68812326946963000169666922661e+1,
    -0.10006050966910838403183860980e+1, 0.77771377980534432092869265740,
    -0.27782057523535084065932004339e+1, -0.60196695231264120758267380846e+2,
    0.84320405506677161018159903784e+2, 0.11992291136182789328035130030e+2]
_D[3, [0, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15]] = [
    -0.25693933462703749003312586129e+2, -0.15418974869023643374053993627e+3,
    -0.23152937917604549567536039109e+3, 0.35763911791061412378285349910e+3,
    0.93405324183624310003907691704e+2, -0.37458323136451633156875139351e+2,
    0.10409964950896230045147246184e+3, 0.29840293426660503123344363579e+2,
    -0.43533456590011143754432175058e+2, 0.96324553959188282948394950600e+2,
    -0.39177261675615439165231486172e+2, -0.14972683625798562581422125276e+3]

# Nonzero columns of the error estimators and of the dense-output rows, as constants.
_E53 = tuple((j, float(_E5[j]), float(_E3[j])) for j in range(13)
             if _E5[j] != 0.0 or _E3[j] != 0.0)
_D_COLS = tuple((j, float(_D[0, j]), float(_D[1, j]), float(_D[2, j]), float(_D[3, j]))
                for j in range(16) if np.any(_D[:, j] != 0.0))

_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0
_ERROR_EXPONENT = -1.0 / 8.0   # error estimator of order 7

# Slots of the integrator's scalar state vector (a float64 array, so that one kernel
# signature serves every call and the state survives between calls).
S_T = 0            # time of the integrator's state y (end of the last step), s
S_H = 1            # proposed size of the next step, s
S_T_OLD = 2        # start of the last step (its dense output is kept), s
S_H_DENSE = 3      # size of the last step, s (0: no dense output yet)
S_STEPS = 4        # accepted steps, cumulative
S_REJECTED = 5     # rejected steps, cumulative
S_NFEV = 6         # right-hand-side evaluations, cumulative
S_DENSE_READY = 7  # 1 when F holds the last step's interpolant
N_SLOTS = 8


@register_jitable
def _stages(model, y, h, K, ytmp, par, rows, s0):
    """Stages s0, s0 + 1, ... for the given rows: K[s] = f(y + h sum_j A[s, j] K[j])."""
    n = y.shape[0]
    s = s0
    for row in literal_unroll(rows):
        for i in range(n):
            acc = 0.0
            for ja in row:
                acc += ja[1] * K[ja[0], i]
            ytmp[i] = y[i] + h * acc
        _rhs(model, ytmp, par, K[s])
        s += 1


@register_jitable
def _error_norm(K, h, y, y_new, rtol, atol):
    """scipy's DOP853 error norm (the 5th- and 3rd-order estimators, blended)."""
    n = y.shape[0]
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        sc = atol[i] + rtol * max(abs(y[i]), abs(y_new[i]))
        a5 = 0.0
        a3 = 0.0
        for je in _E53:
            a5 += je[1] * K[je[0], i]
            a3 += je[2] * K[je[0], i]
        a5 /= sc
        a3 /= sc
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@register_jitable
def _make_dense(model, y_old, y, f_old, f_new, h, K, F, ytmp, par):
    """The 7th-order interpolant of the step y_old -> y (3 extra stages)."""
    n = y.shape[0]
    _stages(model, y_old, h, K, ytmp, par, _ROWS_DENSE, 13)
    for i in range(n):
        dy = y[i] - y_old[i]
        F[0, i] = dy
        F[1, i] = h * f_old[i] - dy
        F[2, i] = 2.0 * dy - h * (f_new[i] + f_old[i])
        d0 = 0.0
        d1 = 0.0
        d2 = 0.0
        d3 = 0.0
        for jd in _D_COLS:
            k = K[jd[0], i]
            d0 += jd[1] * k
            d1 += jd[2] * k
            d2 += jd[3] * k
            d3 += jd[4] * k
        F[3, i] = h * d0
        F[4, i] = h * d1
        F[5, i] = h * d2
        F[6, i] = h * d3


@register_jitable
def _interpolate(F, y_old, x, out_row):
    """Evaluate the interpolant at x = (t - t_old) / h in [0, 1] (scipy's Horner form)."""
    n = y_old.shape[0]
    for i in range(n):
        v = 0.0
        for k in range(7):
            v += F[6 - k, i]
            if k % 2 == 0:
                v *= x
            else:
                v *= 1.0 - x
        out_row[i] = v + y_old[i]


@register_jitable
def _initial_step(model, y, f, par, rtol, atol, ytmp, ftmp):
    """scipy's select_initial_step (Hairer's hinit) for an order-7 error estimator."""
    n = y.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol[i] + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (f[i] / sc) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    for i in range(n):
        ytmp[i] = y[i] + h0 * f[i]
    _rhs(model, ytmp, par, ftmp)
    d2 = 0.0
    for i in range(n):
        sc = atol[i] + abs(y[i]) * rtol
        d2 += ((ftmp[i] - f[i]) / sc) ** 2
    d2 = math.sqrt(d2 / n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1)


def _dop853_advance(model, par, t_eval, rtol, atol, max_step, max_steps,
                    st, y, f, y_old, f_old, K, F, ytmp, out):
    """Advance a DOP853 integration through the times t_eval, filling out[i] = y(t_eval[i]).

    The integrator never clips a step to an output time: it steps freely and reads the
    outputs from each step's 7th-order interpolant, computed only for steps that contain
    an output time. The last step's interpolant is kept (F, y_old, st[S_T_OLD],
    st[S_H_DENSE]), so the next call may ask for times inside it, and a run split into
    several calls gives the same bits as one call.

    Args:
        model: MODEL_FULL or MODEL_AVERAGED.
        par: the model's parameter vector.
        t_eval: (m,) increasing times, s, none before st[S_T_OLD].
        rtol: relative tolerance.
        atol: (n,) absolute tolerances (state units).
        max_step: largest step, s (inf for none).
        max_steps: limit on accepted steps here.
        st: (N_SLOTS,) scalar state, updated.
        y, f: (n,) state and f(y) at st[S_T], updated.
        y_old, f_old: (n,) at the start of the last step.
        K, F, ytmp: (16, n), (7, n) and (n,) work arrays.
        out: (m, n) results.

    Returns:
        A STATUS_* code.
    """
    n = y.shape[0]
    m = t_eval.shape[0]
    t = st[S_T]
    h_abs = st[S_H]
    steps = 0
    i = 0
    status = STATUS_OK
    while i < m:
        te = t_eval[i]
        if te <= t:
            if te == t:
                for k in range(n):
                    out[i, k] = y[k]
            elif st[S_DENSE_READY] == 1.0 and te >= st[S_T_OLD]:
                _interpolate(F, y_old, (te - st[S_T_OLD]) / st[S_H_DENSE], out[i])
            else:
                status = STATUS_BEFORE_DENSE_INTERVAL
                break
            i += 1
            continue
        if steps >= max_steps:
            status = STATUS_TOO_MANY_STEPS
            break
        # One accepted step from t, with as many rejections as it takes.
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs > max_step:
            h_abs = max_step
        accepted = False
        rejected = False
        h = h_abs
        while not accepted:
            if h_abs < min_step:
                status = STATUS_STEP_TOO_SMALL
                break
            h = h_abs
            for k in range(n):
                K[0, k] = f[k]
            # stages 1..11, then the solution ytmp and its f in K[12] (FSAL)
            _stages(model, y, h, K, ytmp, par, _ROWS_STEP, 1)
            st[S_NFEV] += 12.0
            err = _error_norm(K, h, y, ytmp, rtol, atol)
            if err < 1.0:
                if err == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * err ** _ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                if err != err:   # NaN: the stages left the domain; shrink hard
                    factor = _MIN_FACTOR
                else:
                    factor = max(_MIN_FACTOR, _SAFETY * err ** _ERROR_EXPONENT)
                h_abs *= factor
                rejected = True
                st[S_REJECTED] += 1.0
        if not accepted:
            break
        finite = True
        for k in range(n):
            if not math.isfinite(ytmp[k]):
                finite = False
        if not finite:
            status = STATUS_NOT_FINITE
            break
        for k in range(n):
            y_old[k] = y[k]
            f_old[k] = f[k]
            y[k] = ytmp[k]
            f[k] = K[12, k]
        st[S_T_OLD] = t
        st[S_H_DENSE] = h
        t = t + h
        steps += 1
        st[S_STEPS] += 1.0
        if t_eval[i] <= t:
            _make_dense(model, y_old, y, f_old, f, h, K, F, ytmp, par)
            st[S_NFEV] += 3.0
            st[S_DENSE_READY] = 1.0
        else:
            st[S_DENSE_READY] = 0.0
    st[S_T] = t
    st[S_H] = h_abs
    return status


dop853_advance_numpy = _dop853_advance
"""The fallback: the same algorithm, run by the Python interpreter on numpy arrays."""

if HAVE_NUMBA:
    dop853_advance_compiled = njit(cache=True)(_dop853_advance)
    _initial_step_compiled = njit(cache=True)(_initial_step)
    _rhs_compiled = njit(cache=True)(_rhs)
else:  # pragma: no cover
    dop853_advance_compiled = None  # type: ignore[assignment]
    _initial_step_compiled = None  # type: ignore[assignment]
    _rhs_compiled = None  # type: ignore[assignment]


class Dop853:
    """A DOP853 integration of one of the models above, resumable call after call.

    Args:
        model: MODEL_FULL or MODEL_AVERAGED.
        par: (p,) parameter vector (:data:`FULL_PARAMETERS` or :data:`AVERAGED_PARAMETERS`).
        t0_s: initial time, s.
        y0: (n,) initial state.
        rtol: relative tolerance.
        atol: (n,) absolute tolerances, state units.
        backend: 'compiled' (numba), 'numpy' (the fallback) or 'auto' (compiled if numba
            is importable).
        max_step_s: largest step, s.
        first_step_s: first step, s (None: Hairer's estimate).

    Deterministic: the same sequence of calls gives the same bits.
    """

    def __init__(self, model, par, t0_s, y0, rtol, atol, backend='auto',
                 max_step_s=math.inf, first_step_s=None):
        if backend == 'auto':
            backend = 'compiled' if HAVE_NUMBA else 'numpy'
        if backend not in ('compiled', 'numpy'):
            raise ValueError(f"backend = {backend!r}: must be 'compiled', 'numpy' or 'auto'")
        if backend == 'compiled' and not HAVE_NUMBA:
            raise ValueError("backend = 'compiled': numba is not installed")
        self.backend = backend
        self.model = int(model)
        self.par = np.ascontiguousarray(par, dtype=np.float64)
        y0 = np.ascontiguousarray(y0, dtype=np.float64)
        n = y0.shape[0]
        self.rtol = float(rtol)
        self.atol = np.ascontiguousarray(np.broadcast_to(atol, (n,)), dtype=np.float64)
        self.max_step_s = float(max_step_s)
        self.y = y0.copy()
        self.f = np.empty(n)
        self.y_old = y0.copy()
        self.f_old = np.empty(n)
        self.K = np.zeros((16, n))
        self.F = np.zeros((7, n))
        self.ytmp = np.empty(n)
        self.st = np.zeros(N_SLOTS)
        self.st[S_T] = float(t0_s)
        self.st[S_T_OLD] = float(t0_s)
        rhs = _rhs_compiled if backend == 'compiled' else _rhs
        rhs(self.model, self.y, self.par, self.f)
        self.st[S_NFEV] = 1.0
        if first_step_s is None:
            init = _initial_step_compiled if backend == 'compiled' else _initial_step
            first_step_s = init(self.model, self.y, self.f, self.par, self.rtol, self.atol,
                                self.ytmp, self.f_old)
            self.st[S_NFEV] += 1.0
        self.st[S_H] = float(first_step_s)
        self._advance = (dop853_advance_compiled if backend == 'compiled'
                         else dop853_advance_numpy)

    @property
    def t_s(self) -> float:
        """Time of the integrator's state (end of its last step), s."""
        return float(self.st[S_T])

    @property
    def steps(self) -> int:
        return int(self.st[S_STEPS])

    @property
    def rejected_steps(self) -> int:
        return int(self.st[S_REJECTED])

    @property
    def nfev(self) -> int:
        return int(self.st[S_NFEV])

    def advance(self, t_eval_s, max_steps=10**9) -> np.ndarray:
        """The state at the times t_eval_s ((m,) increasing, s), as an (m, n) array.

        Raises RuntimeError if the integration fails (see STATUS_MESSAGES).
        """
        t_eval_s = np.ascontiguousarray(t_eval_s, dtype=np.float64)
        out = np.empty((t_eval_s.shape[0], self.y.shape[0]))
        status = self._advance(self.model, self.par, t_eval_s, self.rtol, self.atol,
                               self.max_step_s, int(max_steps), self.st, self.y, self.f,
                               self.y_old, self.f_old, self.K, self.F, self.ytmp, out)
        if status != STATUS_OK:
            raise RuntimeError(f'DOP853 stopped at t = {self.t_s!r} s: '
                               f'{STATUS_MESSAGES.get(int(status), status)}')
        return out
