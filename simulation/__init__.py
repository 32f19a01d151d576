"""Simulation and studies on the generated C: the ctypes binding, the paper's experiment."""
