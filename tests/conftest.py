"""Shared test configuration: hypothesis profiles, a headless matplotlib, strict numpy errors.

Profiles (select with the environment variable HYPOTHESIS_PROFILE, default "ci"):

* ``ci`` -- derandomized (reproducible), no deadline, modest example counts so that
  ``python -m pytest tests/stabcheck`` stays within a few minutes on two cores;
* ``thorough`` -- ten times the examples, still without deadline, randomized.
"""

import os

import matplotlib
import numpy as np
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")
# floating-point trouble is reported, never silent (not "raise": matplotlib's 3-D projection
# and cvxpy's geo_mean value overflow/NaN harmlessly in other suites)
np.seterr(all="warn", under="ignore")

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=25,
                          suppress_health_check=[HealthCheck.too_slow], print_blob=True)
settings.register_profile("thorough", deadline=None, max_examples=250,
                          suppress_health_check=[HealthCheck.too_slow], print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
