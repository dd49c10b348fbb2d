"""The bottom layer: parameters, condition sets and conditions, Lemma 3's constants, the control law's
sympy model.  Imports nothing else of the project."""
