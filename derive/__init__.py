"""Symbolic derivation of the inertia wheel pendulum paper: the single source of truth.

Every equation of Moreno-Valenzuela et al. (2016) that the toolchain uses lives here once,
named after its equation number (``eq22_model_based_control``). Downstream code (codegen/,
the stability check, the report) only consumes these expressions.
"""
