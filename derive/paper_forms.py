"""The paper's equations as printed (transcribed from the extracted text), to check against.

These are the second opinion for every derived expression: derive/ computes, this module
states what the paper says. Dots and hats lost in the PDF extraction are restored where the
context leaves no doubt (noted per equation); errata are transcribed as printed, and the
corrected forms of NOTES.md are given beside them.
"""
import sympy as sp

from . import control_laws as laws
from .symbols import (alpha, ddqd, delta, dq1, dq2, dqd, dy, eps, eta2, g, kappa, kd, ki, kp, phi, q1,
                      qd, sliding_variable, t, tau, theta, theta_tilde, y, z)

phi1, phi2, phi3, phi4, phi5 = phi
theta1, theta2, theta3, theta4, theta5 = theta
beta = phi1 * phi2 - phi2**2
paper_alpha = alpha  # (32), (34), (35) print 'alpha' where beta belongs (erratum 1)


def eq1():
    """M, g(q), fv(q') of (1)."""
    return (sp.Matrix([[phi1, phi2], [phi2, phi2]]), sp.Matrix([-phi3 * g * sp.sin(q1), 0]),
            sp.Matrix([phi4 * dq1, phi5 * dq2]))


def table1_units_of_friction():
    """Table 1 prints the units of phi4, phi5 as N m rad/s (erratum 6)."""
    return "N*m*rad/s"


def eq3_fz():
    """fz1, fz2 as printed after (8)."""
    return sp.Matrix([
        (phi2 * phi5 * dq2 - phi2 * phi4 * dq1 + g * phi3 * phi2 * sp.sin(q1)) / beta,
        (-phi1 * phi5 * dq2 + phi2 * phi4 * dq1 - g * phi3 * phi2 * sp.sin(q1)) / beta,
    ])


def eq4_gz():
    """(4): gz = (1/det M) [-phi2, phi1]^T."""
    return sp.Matrix([-phi2, phi1]) / beta


def eq13():
    """(13): (beta/phi2) e1'' = (beta/phi2) qd'' - phi5 q2' + phi4 q1' - g phi3 sin q1 + tau."""
    return beta / phi2 * ddqd - phi5 * dq2 + phi4 * dq1 - g * phi3 * sp.sin(q1) + tau


def eq14_18():
    """(14)-(18) as defined in the paper."""
    return sp.Matrix([beta / phi2, phi4, phi5, phi3, beta / phi1])


def notes_inverse_map():
    """NOTES.md: phi1 = theta1^2/(theta1 - theta5), phi2 = theta1 theta5/(theta1 - theta5)."""
    return sp.Matrix([theta1**2 / (theta1 - theta5), theta1 * theta5 / (theta1 - theta5), theta4, theta2, theta3])


def eq21():
    """(21): theta1 y'' = theta1 qd'' + theta2 q1' - theta3 q2' - theta4 g sin q1 + tau."""
    return theta1 * ddqd + theta2 * dq1 - theta3 * dq2 - theta4 * g * sp.sin(q1) + tau


def eq24(sign_argument="y"):
    """(24): theta1 y'' = -kp y - kd y' - delta sign(.) (printed with sign(y), argument unclear)."""
    return -kp * y - kd * dy - delta * sp.sign(laws.sign_term_argument(sign_argument))


def eq26(sign_argument="y"):
    """(26): theta5 q2'' as printed."""
    c = (theta1 - theta5) / theta1
    return (-theta1 * ddqd - theta2 * c * dq1 + g * theta4 * c * sp.sin(q1) - kp * y - kd * dy
            - delta * sp.sign(laws.sign_term_argument(sign_argument)))


def eq26_coupling_identity():
    """(26)'s coefficient (theta1 - theta5)/theta1, which NOTES (erratum 2) says is 1 - phi2/phi1."""
    return (theta1 - theta5) / theta1, 1 - phi2 / phi1


def eq28():
    """(28): eta2 = q2'/g2 - e1'/g1 with g1 = 1/theta1, g2 = 1/theta5 (the input field of (5)-(8))."""
    return theta5 * dq2 - theta1 * dy


def eq31():
    """(31): eta1' = (eta2 + theta1 y')/theta5 (the dot on y is lost in the extraction)."""
    return (eta2 + theta1 * dy) / theta5


def eq32_printed():
    """(32) as printed: theta1(-qd'' - theta2 theta5/alpha (qd' - y') + g theta1 theta5/alpha sin(qd - y))."""
    return theta1 * (-ddqd - theta2 * theta5 / paper_alpha * (dqd - dy)
                     + g * theta1 * theta5 / paper_alpha * sp.sin(qd - y))


def eq32_notes():
    """(32) as NOTES.md corrects it: -theta1 qd'' - c theta2 q1' + c g theta4 sin q1, c = theta1 theta5/beta."""
    beta_theta = theta1**2 * theta5 / (theta1 - theta5)
    c = theta1 * theta5 / beta_theta
    return -theta1 * ddqd - c * theta2 * (dqd - dy) + c * g * theta4 * sp.sin(qd - y)


def eq34_printed():
    return eq32_printed().subs({y: 0, dy: 0})


def eq34_notes():
    return eq32_notes().subs({y: 0, dy: 0})


def eq35_printed(qd_t):
    """(35) as printed: eta2(0) but not the qd(0), qd'(0) terms; alpha for beta, theta1 for theta4."""
    s = sp.Symbol("s", real=True)
    eta2_0 = sp.Symbol("eta2_0", real=True)
    integral = sp.Integral(sp.sin(qd_t.subs(t, s)), (s, 0, t))
    return eta2_0 + theta1 * (-qd_t.diff(t) - theta2 * theta5 / paper_alpha * qd_t
                              + g * theta1 * theta5 / paper_alpha * integral)


def eq38():
    """(38): f(x) = theta1 qd'' - theta3 q2' + theta2 q1' - theta4 g sin q1."""
    return theta1 * ddqd - theta3 * dq2 + theta2 * dq1 - theta4 * g * sp.sin(q1)


def eq40_sum(neurons):
    """(40) as printed: sum_i w_i tanh(sum_j v_ij x_j + v_0i), with v_ij = V[j, i] (erratum 3)."""
    v = laws.nn_input_weights(neurons)
    x = laws.nn_input()
    w = laws.nn_output_weights(neurons)
    return sum(w[i] * sp.tanh(sum(v[j + 1, i] * x[j] for j in range(4)) + v[0, i]) for i in range(neurons))


def eq42(neurons, w_tilde):
    """(42): theta1 y'' = W_tilde^T sigma - kp y - kd y' - delta sgn(alpha y + y') + eps."""
    sigma = laws.nn_activation(neurons)
    return (w_tilde.T * sigma)[0] - kp * y - kd * dy - delta * sp.sign(sliding_variable()) + eps


def eq44(neurons):
    """(44): W_tilde' = -(alpha y + y') N sigma + kappa |alpha y + y'| N W_hat."""
    s = sliding_variable()
    n_gains = laws.nn_adaptation_gains(neurons)
    return -s * n_gains * laws.nn_activation(neurons) + kappa * sp.Abs(s) * n_gains * laws.nn_output_weights(neurons)


def eq46_printed_bound():
    """(46) as printed: 0 < alpha < 2 sqrt(kp/theta1)."""
    return 2 * sp.sqrt(kp / theta1)


def _q_form():
    x = sp.Matrix([y, dy])
    q = sp.Matrix([[alpha * kp, alpha * kd / 2], [alpha * kd / 2, kd - alpha * theta1]])
    return (x.T * q * x)[0]


def eq47(neurons, w_tilde, w_tilde_rate):
    """(47), second line: U' with W_tilde' free."""
    s = sliding_variable()
    n_inv = laws.nn_adaptation_gains(neurons).inv()
    sigma = laws.nn_activation(neurons)
    return (-kd * dy**2 - alpha * kp * y**2 - alpha * kd * y * dy + alpha * theta1 * dy**2
            - delta * sp.Abs(s) + s * eps + s * (w_tilde.T * sigma)[0] + (w_tilde.T * n_inv * w_tilde_rate)[0])


def eq47_after_adaptation(w_ideal, w_tilde):
    """After (47): -x^T Q x - delta|s| + s eps + kappa|s| W_tilde^T (W - W_tilde)."""
    s = sliding_variable()
    return -_q_form() - delta * sp.Abs(s) + s * eps + kappa * sp.Abs(s) * (w_tilde.T * (w_ideal - w_tilde))[0]


def eq48_printed_bound():
    """(48): delta > eps + kappa mu^2/4 (printed with eps itself; needs a bound eps_bar, erratum 4)."""
    from .symbols import mu
    return eps + kappa * mu**2 / 4


def eq49_printed_bounds():
    """(49): 0 < alpha < min{kd/theta1, kp kd/(kd^2/4 + kp theta1)}."""
    return (kd / theta1, kp * kd / (kd**2 / 4 + kp * theta1))


def eq50_printed_bounds():
    """(50) = (66): 0 < alpha < min{sqrt(kp/theta1), kd/theta1, kp kd/(kp theta1 + kd^2/4)}."""
    return (sp.sqrt(kp / theta1), kd / theta1, kp * kd / (kp * theta1 + kd**2 / 4))


def eq56():
    """(56): (51) rewritten with the errors theta_tilde = theta - theta_hat."""
    e1, e2, e3, e4 = theta_tilde
    return (-kp * y - kd * dy - delta * sp.sign(sliding_variable()) - theta1 * ddqd - theta2 * dq1
            + theta3 * dq2 + theta4 * g * sp.sin(q1) + e1 * ddqd + e2 * dq1 - e3 * dq2 - e4 * g * sp.sin(q1))


def eq58():
    """(58): theta1 y'' = -kp y - kd y' - delta sgn(y' + alpha y) + Phi theta_tilde."""
    regressor = eq59()
    return -kp * y - kd * dy - delta * sp.sign(sliding_variable()) + (regressor * sp.Matrix(theta_tilde))[0]


def eq59():
    """(59): Phi = [qd'', q1', -q2', -g sin q1]."""
    return sp.Matrix([[ddqd, dq1, -dq2, -g * sp.sin(q1)]])


def eq62(theta_tilde_rate, gamma):
    """(62): U' = -x^T Q x - delta|s| + theta_tilde^T [Phi^T s + Gamma^-1 theta_tilde']."""
    s = sliding_variable()
    e = sp.Matrix(theta_tilde)
    return -_q_form() - delta * sp.Abs(s) + (e.T * (eq59().T * s + gamma.inv() * theta_tilde_rate))[0]


def eq63_printed(gamma):
    """(63) as printed: theta' = -Gamma Phi^T s, which is the law for theta_tilde, not theta_hat."""
    return -gamma * eq59().T * sliding_variable()


def eq64():
    """(64): U' = -x^T Q x (and the -delta|s| the paper bounds away)."""
    return -_q_form() - delta * sp.Abs(sliding_variable())


def eq65_printed_bound():
    """(65): alpha < kp kd / (kp theta1 + kd^2/4)."""
    return kp * kd / (kp * theta1 + kd**2 / 4)


# --- The laws that end up in C, as printed (derive/control_laws.py types them as design inputs) ---

def eq39_printed(neurons):
    """(39): tau = -f_hat(x) - kp y - kd y' - delta sign(alpha y + y'), f_hat the sum of (40)."""
    return -eq40_sum(neurons) - kp * y - kd * dy - delta * sp.sign(alpha * y + dy)


def eq43_printed(neurons):
    """(43): W_hat' = (alpha y + y') N sigma(V^T x_bar) - kappa |alpha y + y'| N W_hat (hats restored)."""
    s = alpha * y + dy
    n_gains = laws.nn_adaptation_gains(neurons)
    v, x = laws.nn_input_weights(neurons), laws.nn_input()
    sigma = sp.Matrix([sp.tanh(sum(v[j + 1, i] * x[j] for j in range(4)) + v[0, i]) for i in range(neurons)])
    return s * n_gains * sigma - kappa * sp.Abs(s) * n_gains * laws.nn_output_weights(neurons)


def eq51_printed():
    """(51): tau = -kp y - kd y' - delta sign(y' + alpha y) - th1 qd'' - th2 q1' + th3 q2' + th4 g sin q1."""
    h1, h2, h3, h4 = sp.symbols("theta_hat1:5", real=True)
    return (-kp * y - kd * dy - delta * sp.sign(dy + alpha * y) - h1 * ddqd - h2 * dq1 + h3 * dq2
            + h4 * g * sp.sin(q1))


def eq67_printed():
    """(67): tau = -kp y - ki int_0^t y(rho) d rho - kd y', the integral named z."""
    return -kp * y - ki * z - kd * dy


def eq69_printed():
    """(69): qd = a sin(omega t) + b."""
    a, w, b = sp.symbols("a omega b", real=True)
    return a * sp.sin(w * t) + b
