"""Shared test configuration: hypothesis profiles, a headless matplotlib, strict numpy errors.

Profiles (select with the environment variable HYPOTHESIS_PROFILE, default "ci"), defined once in
``stabcheck.validation.strategies.PROFILES``:

* ``ci`` -- derandomized (reproducible), no deadline, no example database, modest example counts
  so that ``python -m pytest tests/stabcheck`` stays within a few minutes on two cores;
* ``thorough`` -- ten times the examples, still without deadline, randomized.

Hypothesis's pool of literal constants from local modules is switched off
(``ignore_local_constants``), so that adding or importing a module does not change the
examples of unrelated tests.
"""

import os

import matplotlib
import numpy as np
from hypothesis import settings

from stabcheck.validation.strategies import ignore_local_constants, register_profiles

matplotlib.use("Agg")
# floating-point trouble is reported, never silent (not "raise": matplotlib's 3-D projection
# and cvxpy's geo_mean value overflow/NaN harmlessly in other suites)
np.seterr(all="warn", under="ignore")
register_profiles()
# derandomised examples that depend on the test alone, not on which project modules are imported
ignore_local_constants()
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
