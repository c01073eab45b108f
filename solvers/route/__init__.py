"""Route (TAMP) backends: the ``greedy`` baseline and the exact and reference solvers
``cpsat`` and ``routing`` (OR-Tools), ``milp`` (cvxpy), ``scip-bc`` (SCIP)."""
