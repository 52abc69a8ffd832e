"""The publication's curve written as a plug-in policy: the template to start from.

k_t = k_max / (1 + exp(-(rho / slope - intercept))), rho the density within the
aircraft's range (aircraft per square mile). It gives the same k_t, to the last bit, as
the built-in ``curve`` (``kt.mode = "adaptive"``), so a run with it is the same run:
the difference between the two is what a policy written in Python costs.

Use it in a scenario::

    [kt]
    mode = "policy"
    policy = "../examples/policies/curve.py:PaperCurve"   # relative to the scenario file
"""

import numpy as np


class PaperCurve:
    """The publication's sigmoid of the density in range, as a plug-in."""

    def __init__(self, k_max=6.024, slope=0.0005, intercept=15.193):
        self.k_max, self.slope, self.intercept = float(k_max), float(slope), float(intercept)

    def kt(self, obs):
        x = obs.rho / self.slope - self.intercept
        e = float(np.exp(-abs(x)))  # the stable logistic: exp never overflows
        if x >= 0:
            return self.k_max / (1.0 + e)
        return self.k_max * e / (1.0 + e)
