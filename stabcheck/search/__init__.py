"""Convex programs for the auxiliary parameters, the exact decision, certificates and sweeps."""
