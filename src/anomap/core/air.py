"""Humid air: the wet-bulb temperature, the coldest a wet surface gets by evaporation.

Shared by the simulator (how cold a wetted member of the plenum becomes) and the change
detection (below how much thermal contrast a leak cannot be told from dry: the STF-Inspector
"undecidable" outcome).
"""

from __future__ import annotations

import math

import numpy as np


def wet_bulb_c(temperature_c: float, humidity: float) -> float:
    """Wet-bulb temperature, °C, of air at ``temperature_c`` and relative ``humidity`` (0..1):
    Stull (2011), J. Appl. Meteor. Climatol. 50, 2267, an empirical fit valid for 5-99 % RH and
    -20-50 °C, within 0.3 °C. Humidity is clipped to that range."""
    t = float(temperature_c)
    rh = 100.0 * float(np.clip(humidity, 0.05, 0.99))
    return float(
        t * math.atan(0.151977 * math.sqrt(rh + 8.313659))
        + math.atan(t + rh)
        - math.atan(rh - 1.676331)
        + 0.00391838 * rh**1.5 * math.atan(0.023101 * rh)
        - 4.686035
    )
