"""stabcheck: verify the stability conditions of a boundary-controlled vibrating string.

The paper: boundary control of a vibrating string with a tip mass, tanh input
saturation, a barrier-Lyapunov output constraint and a Nussbaum gain
(IEEE Access, 2020, DOI 10.1109/ACCESS.2020.2983054).  This package checks its
gain conditions (44)-(51) and Lemma 3 exactly, searches the auxiliary Lyapunov
parameters by convex programming, simulates the closed loop and audits the proof.
"""

__version__ = "0.1.0"
