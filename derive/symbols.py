"""The symbols shared by every derivation, named as in the paper.

State and signals are plain real symbols (q1, dq1 = q1', ddq1 = q1'' ...); the Euler-Lagrange
step in model.py uses functions of time and maps them onto these afterwards.
"""
import sympy as sp

t = sp.Symbol("t", real=True)
g = sp.Symbol("g", positive=True)  # gravitational acceleration

# Physical parameters of Table 1 (pendulum 1, wheel 2).
m1, m2, I1, I2, l1, lc1 = sp.symbols("m1 m2 I1 I2 l1 lc1", positive=True)
fv1, fv2 = sp.symbols("fv1 fv2", nonnegative=True)
PHYSICAL = (m1, I1, lc1, l1, m2, I2, fv1, fv2)

# Grouped parameters phi1..phi5 (Table 1) and theta1..theta5 (14)-(18).
phi = sp.symbols("phi1:6", positive=True)
phi1, phi2, phi3, phi4, phi5 = phi
theta = sp.symbols("theta1:6", positive=True)
theta1, theta2, theta3, theta4, theta5 = theta

# Generalised coordinates and their derivatives as plain symbols.
q1, q2, dq1, dq2, ddq1, ddq2 = sp.symbols("q1 q2 dq1 dq2 ddq1 ddq2", real=True)
tau = sp.Symbol("tau", real=True)  # wheel input (servo-amplifier voltage, tau = v)

# Reference and output: qd, qd', qd''; y = e1 = qd - q1 (10), (19), and its derivatives.
qd, dqd, ddqd = sp.symbols("qd dqd ddqd", real=True)
y, dy, ddy = sp.symbols("y dy ddy", real=True)

# Gains of the controllers.
kp, kd, ki, alpha, delta = sp.symbols("k_p k_d k_i alpha delta", positive=True)
z = sp.Symbol("z", real=True)  # PID integral state, z' = y

# Estimates of the RAC (60) and their errors (52)-(55).
theta_hat = sp.symbols("theta_hat1:5", real=True)
theta_tilde = sp.symbols("theta_tilde1:5", real=True)

# NNC: adaptation constant, approximation error and its bound, bound on the ideal weights.
kappa = sp.Symbol("kappa", positive=True)
eps = sp.Symbol("epsilon", real=True)
eps_bar, mu = sp.symbols("epsilon_bar mu", positive=True)

# Normal-form coordinates (27)-(28).
eta1, eta2 = sp.symbols("eta1 eta2", real=True)


def sliding_variable():
    """s = alpha y + y', the combination every robust term and adaptation law acts on."""
    return alpha * y + dy
