"""One check per step of Section III, grouped as the paper groups them.

* :mod:`.design`      (10)-(30): the backstepping design and the bound on Ha;
* :mod:`.lyapunov`    (31)-(36): the functional H and Lemma 3's sandwich;
* :mod:`.derivatives` (37)-(43): the bounds on Hb, Hc and H;
* :mod:`.conditions`  (44)-(51): the gain conditions as coefficients of (43);
* :mod:`.conclusion`  (52)-(61) and Theorem 1;
* :mod:`.sharpened`   the corrected and sharpened condition sets;
* :mod:`.reduction`   the feasibility reduction used as an infeasibility certificate.

Every module exposes ``steps()`` (the :class:`~proofs.core.ProofStep` results)
and ``claims()`` (the claims as data, for the mutation tests).
"""
