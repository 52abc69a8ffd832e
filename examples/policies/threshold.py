"""A threshold law: no traffic-following below a density, full following above it.

The idea it tests: traffic-following pays only once the airspace is congested, so an
aircraft should follow traffic fully or not at all, switching where congestion starts.
By default it switches at the critical accumulation of the airspace's capacity
(docs/capacity.md: the outflow of arrivals is largest at about 30.6 aircraft in the
91-cell airspace under adaptive k_t), as a density over the reference disc of
1786.78 square miles: 0.0171 aircraft per square mile.
"""

CRITICAL_ACCUMULATION = 30.6  # aircraft (docs/capacity.md, adaptive k_t)
REFERENCE_DISC_SQ_MI = 1786.78  # the reference disc of the 5-ring, 2.5-mile grid


class Threshold:
    """k_t = `low` below the density `rho_switch`, `high` at or above it."""

    def __init__(self, rho_switch=CRITICAL_ACCUMULATION / REFERENCE_DISC_SQ_MI, low=0.0,
                 high=6.024):
        if not rho_switch > 0:
            raise ValueError(f"rho_switch must be > 0 aircraft per square mile, got {rho_switch}")
        self.rho_switch, self.low, self.high = float(rho_switch), float(low), float(high)

    def kt(self, obs):
        return self.high if obs.rho >= self.rho_switch else self.low
