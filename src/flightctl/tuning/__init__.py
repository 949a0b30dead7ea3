"""Gain tuning by exact sensitivities through the compiled closed loop.

A layer above the campaigns: the training and validation samples are campaign samples
(``samples``), the cost of a run and its gradient w.r.t. the gains come from
``flightctl.sim.sensitivity`` (reverse-mode AD through the rolled, compiled run), the problem
(tuned gains, bounds, effort and deflection constraints, cost weights) is ``problem``, the
aggregate over the samples (mean, CVaR, max) is ``objective``, SciPy SLSQP with the exact
gradients is ``solver``, validation runs are ``validate``, paired statistics and the fair
comparison of two tuned controllers are ``compare``, and the files a tuning writes are
``report``. ``flightctl tune`` is the command line.
"""
