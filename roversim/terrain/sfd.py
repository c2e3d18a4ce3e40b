"""Rock size-frequency laws as data, and sampling rock diameters from them.

Every preset is a data row (law, parameters, diameter range of validity, source):

- Surveyor I, III, VI, VII and Chang'E-3: cumulative power laws N(>=D) = K D^gamma per m^2,
  D in metres; in-situ fits of Li et al. 2017 as compiled in a public rock-SFD-vs-age compilation
  [S]. The Surveyor counts go back to Shoemaker & Morris (1969/1970), reproduced in the Lunar
  Sourcebook (Heiken, Vaniman & French 1991). Surveyor VII (Tycho ejecta) is the rockiest and the
  default: 1.05 rocks/m^2 >= 0.1 m, 0.018 >= 0.5 m, 0.0031 >= 1 m.
- NASA Ames synthterrain engineering presets (low / high blockiness) and the VIPER environmental
  specification [S], valid 0.1-2 m.
- Golombek et al. 2003 [P] Mars exponential model: cumulative fractional area
  F_k(D) = k exp(-q D), q = 1.79 + 0.152 / k, whose cumulative number per m^2 is
  N(>=D) = (4 k q / (pi D)) E2(q D) (E2 the generalised exponential integral).
- ``power_law``: a user's own (K, gamma).

Sampling: the expected count in [a, b) is area * (N(a) - N(b)). The diameter range is cut into
logarithmic bins (the study's "count random within each bin of the model"); each bin's count is
Poisson and its diameters follow the truncated law by inverse CDF.
Cintala & McBride (1995, NASA TM-104804) [P] show that Surveyor trends overestimate large blocks,
so going past 2 m gives a warning.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.special import expn

from roversim.config import SITE_NAMES

MAX_VALID_DIAMETER_M = 2.0


@dataclass(frozen=True)
class SizeFrequencyLaw:
    """A cumulative rock size-frequency law N(>=D) in rocks per m^2 (D in metres)."""

    name: str
    kind: str  # "power" or "golombek"
    K: float = 0.0
    gamma: float = 0.0
    k: float = 0.0
    source: str = ""

    def cumulative(self, d: np.ndarray | float) -> np.ndarray:
        """N(>=D) per m^2."""
        d = np.asarray(d, dtype=float)
        if self.kind == "power":
            return self.K * d ** self.gamma
        q = 1.79 + 0.152 / self.k
        return 4.0 * self.k * q / (math.pi * d) * expn(2, q * d)

    def expected_count(self, area_m2: float, d_min: float, d_max: float) -> float:
        """Expected number of rocks with d_min <= D < d_max on ``area_m2``."""
        return float(area_m2 * (self.cumulative(d_min) - self.cumulative(d_max)))

    def inverse_cdf(self, u: np.ndarray, a: float, b: float) -> np.ndarray:
        """Diameters in [a, b) with the law's distribution, for uniforms u in [0, 1)."""
        na, nb = float(self.cumulative(a)), float(self.cumulative(b))
        target = na - u * (na - nb)  # N(D) decreases from na to nb
        if self.kind == "power":
            return (target / self.K) ** (1.0 / self.gamma)
        grid = np.geomspace(a, b, 512)
        vals = self.cumulative(grid)
        # vals decreasing; interpolate log D against N on the reversed (increasing) arrays
        return np.exp(np.interp(target, vals[::-1], np.log(grid)[::-1]))


_SVII = "Li et al. 2017 in-situ fit (Surveyor counts of Shoemaker & Morris 1969/1970) [S]"
PRESETS: dict[str, SizeFrequencyLaw] = {
    "surveyor_i": SizeFrequencyLaw("surveyor_i", "power", K=0.00114, gamma=-2.23, source=_SVII),
    "surveyor_iii": SizeFrequencyLaw("surveyor_iii", "power", K=0.00060, gamma=-2.58, source=_SVII),
    "surveyor_vi": SizeFrequencyLaw("surveyor_vi", "power", K=0.00016, gamma=-2.77, source=_SVII),
    "surveyor_vii": SizeFrequencyLaw("surveyor_vii", "power", K=0.00311, gamma=-2.53, source=_SVII),
    "change3": SizeFrequencyLaw("change3", "power", K=0.00275, gamma=-1.86,
                                source="Li et al. 2017, Chang'E-3 [S]"),
    "synthterrain_low": SizeFrequencyLaw("synthterrain_low", "power", K=1.0e-4, gamma=-1.755,
                                         source="NASA Ames synthterrain, low blockiness [S]"),
    "viper_spec": SizeFrequencyLaw("viper_spec", "power", K=3.0e-4, gamma=-2.482,
                                   source="VIPER environmental specification via synthterrain [S]"),
    "synthterrain_high": SizeFrequencyLaw("synthterrain_high", "power", K=2.0e-3, gamma=-2.661,
                                          source="NASA Ames synthterrain, high blockiness [S]"),
}
if tuple(PRESETS) + ("golombek", "power_law") != SITE_NAMES:  # the schema lists the same sites
    raise ImportError("roversim.config.SITE_NAMES and roversim.terrain.sfd.PRESETS disagree")


def law_for(site: str, *, golombek_k: float = 0.07, K: float | None = None,
            gamma: float | None = None) -> SizeFrequencyLaw:
    """The law for a site name (a preset, ``golombek`` with k, or ``power_law`` with K, gamma)."""
    if site in PRESETS:
        return PRESETS[site]
    if site == "golombek":
        return SizeFrequencyLaw("golombek", "golombek", k=golombek_k,
                                source="Golombek et al. 2003, Mars rock abundance [P]")
    if site == "power_law":
        if K is None or gamma is None:
            raise ValueError("power_law needs K and gamma")
        return SizeFrequencyLaw("power_law", "power", K=K, gamma=gamma, source="user-defined")
    raise ValueError(f"unknown site {site!r}")


def sample_diameters(law: SizeFrequencyLaw, area_m2: float, d_min: float, d_max: float,
                     rng: np.random.Generator, bins_per_decade: int = 10) -> np.ndarray:
    """Draw rock diameters on ``area_m2``: Poisson count per log bin, inverse CDF within it."""
    if d_max > MAX_VALID_DIAMETER_M:
        warnings.warn(f"rock diameters past {MAX_VALID_DIAMETER_M} m extrapolate the Surveyor "
                      "counts, which overestimate large blocks (Cintala & McBride 1995)",
                      stacklevel=2)
    n_bins = max(1, int(math.ceil(bins_per_decade * math.log10(d_max / d_min))))
    edges = np.geomspace(d_min, d_max, n_bins + 1)
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        n = rng.poisson(law.expected_count(area_m2, a, b))
        if n:
            out.append(law.inverse_cdf(rng.random(n), a, b))
    return np.concatenate(out) if out else np.zeros(0)
