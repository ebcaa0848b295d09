"""Pieces shared by the aircraft tasks of §5.5: pitch (§5.5.1, :mod:`amrls.envs.pitch`) and altitude (§5.5.2,
:mod:`amrls.envs.altitude`).

* :func:`approach_reward` — the reward listing after Eq. 5.9 for a task's error e
  and its rate ė (the altitude h and ḣ; the pitch task's θ − θ_ref and θ̇).
"""

from __future__ import annotations

import math

from amrls.utils.jit import kernel

GRAD = math.pi / 180
"""The dissertation's "grad": one degree in radians."""


@kernel
def approach_reward(error, rate, base, toward, band, band_reward):
    """§5.5.2's listing, the non-failing branch: ``base ± toward`` by the sign of ``e·ė``, ``+ band_reward`` in the band.

    ``REWARD`` (``base``), ``+ REWARD1`` (``toward``) when ``e·ė < 0`` (|e| is
    shrinking) and ``− REWARD1`` otherwise, ``+ REWARD2`` (``band_reward``) when
    ``|e| < band`` (h_ideal). The failing branch (``PUNISHMENT``) is the task's.
    """
    r = base
    if error * rate < 0.0:
        r += toward
    else:
        r -= toward
    if abs(error) < band:
        r += band_reward
    return r
