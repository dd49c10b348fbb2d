"""The theorem checked along simulated trajectories: Lyapunov functional, checks, cases, falsification."""
