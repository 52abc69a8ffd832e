"""A smoothed curve: the publication's curve, but k_t moves by at most `step` per update.

The idea it tests: the publication's curve is steep (from near 0 to near 6 between 10
and 18 aircraft in the airspace), so k_t jumps when a batch of aircraft enters and
aircraft that entered a moment apart follow traffic very differently. Letting each
aircraft's k_t move towards the curve by at most `step` per update (every
kt.update_s) makes the fleet's following change gradually. At entry an aircraft takes
the curve's value.
"""

import numpy as np


class SmoothedCurve:
    """The publication's curve, k_t moving towards it by at most `step` per update."""

    def __init__(self, step=1.0, k_max=6.024, slope=0.0005, intercept=15.193):
        if not step > 0:
            raise ValueError(f"step must be > 0, got {step}")
        self.step = float(step)
        self.k_max, self.slope, self.intercept = float(k_max), float(slope), float(intercept)

    def curve(self, rho):
        x = rho / self.slope - self.intercept
        e = float(np.exp(-abs(x)))
        return self.k_max / (1.0 + e) if x >= 0 else self.k_max * e / (1.0 + e)

    def kt(self, obs):
        target = self.curve(obs.rho)
        if obs.prev_kt is None:  # entering the airspace
            return target
        return obs.prev_kt + min(max(target - obs.prev_kt, -self.step), self.step)
