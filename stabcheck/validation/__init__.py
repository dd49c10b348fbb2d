"""The theorem's inequalities along simulated trajectories, with verdicts that cannot flatter it.

Modules, bottom to top (each imports only the ones above it in this list, and
``stabcheck.model``, ``stabcheck.search`` and -- through :mod:`simulation` only -- ``sim``):

* :mod:`~stabcheck.validation.cases` -- initial conditions and disturbances from a flat vector;
* :mod:`~stabcheck.validation.draw` -- reproducible draws of cases (numpy, seeded);
* :mod:`~stabcheck.validation.strategies` -- hypothesis strategies and the test profiles;
* :mod:`~stabcheck.validation.simulation` -- the one door to :mod:`sim` (``Run``, ``RunSettings``);
* :mod:`~stabcheck.validation.lyapunov` -- H of (31), the Nussbaum integrals;
* :mod:`~stabcheck.validation.point` -- the auxiliary point (certified or given);
* :mod:`~stabcheck.validation.verdicts` -- margins with error estimates to three-valued verdicts;
* :mod:`~stabcheck.validation.evidence`, :mod:`~stabcheck.validation.checks` -- the table of checks;
* :mod:`~stabcheck.validation.bounds` -- vacuity of (56) and (61);
* :mod:`~stabcheck.validation.result`, :mod:`~stabcheck.validation.refine`,
  :mod:`~stabcheck.validation.runner` -- results, refinement at matched times, running;
* :mod:`~stabcheck.validation.falsify`, :mod:`~stabcheck.validation.planted`,
  :mod:`~stabcheck.validation.summary` -- the search, its planted test problems, many cases.
"""
