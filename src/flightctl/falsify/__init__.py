"""Falsification: search a box of initial states for a violation of a requirement.

``spec`` (the FALSIFY.toml format and the ARCH-COMP example), ``problem`` (the box, the runs
and their robustness), ``robustness`` (the compiled robustness and its exact gradient),
``methods`` (sampling, black-box optimisers, gradient descent, the Clopper-Pearson bound),
``runner`` (``falsify``: all methods, the counterexample, the landscape, the output folder).
"""
