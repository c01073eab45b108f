"""Path (OPP) backends: the ``straight`` baseline and the references ``lattice``
(shortest time on a fine lattice), ``casadi`` (IPOPT optimal control) and ``ompl-*``
(OMPL's sampling-based planners)."""
