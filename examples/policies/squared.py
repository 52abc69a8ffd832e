"""A different following term: following = k_t * share**2, on the publication's curve.

The idea it tests: the publication's term k_t * share pulls an aircraft towards every
pair of a cell in proportion to its use, so a pair flown once in a quiet cell still
attracts. Squaring the share keeps the pull of the pairs that carry most of a cell's
traffic (a share of 0.8 keeps 0.64) and nearly removes that of rarely used ones (0.1
becomes 0.01): aircraft follow only the strong streams. k_t itself comes from the
publication's curve, so a comparison with adaptive k_t isolates the following term.
"""

import numpy as np


class SquaredShare:
    """The publication's curve for k_t, and the cost's following term k_t * share**2."""

    def __init__(self, k_max=6.024, slope=0.0005, intercept=15.193):
        self.k_max, self.slope, self.intercept = float(k_max), float(slope), float(intercept)

    def kt(self, obs):
        x = obs.rho / self.slope - self.intercept
        e = float(np.exp(-abs(x)))
        return self.k_max / (1.0 + e) if x >= 0 else self.k_max * e / (1.0 + e)

    def following(self, share, kt):
        return kt * np.square(share)
