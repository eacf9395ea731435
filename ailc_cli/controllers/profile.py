"""Reading the previous iteration's profile at a time ``t``: a helper for controllers that learn (spec 7)."""

from __future__ import annotations

import numpy as np

from ..jit import loop_kernel


@loop_kernel
def profile_at(profile: np.ndarray, c0: int, c1: int, t: float, inv_profile_dt: float, out: np.ndarray, o: int) -> None:
    """Linear interpolation at ``t`` of columns ``c0:c1`` of a (N_p, k) profile, into ``out[o:o + c1 - c0]``.

    The profile is sampled every ``1 / inv_profile_dt`` s from ``t = 0``;
    ``t`` outside the grid takes the end values.
    """
    last = profile.shape[0] - 1
    s = t * inv_profile_dt
    k = int(s)
    if k >= last:
        k = last - 1
    if k < 0:
        k = 0
    f = s - k
    if f > 1.0:
        f = 1.0
    g = 1.0 - f
    lo, hi = profile[k, c0:c1], profile[k + 1, c0:c1]
    dst = out[o : o + (c1 - c0)]
    for c in range(dst.shape[0]):  # contiguous rows indexed from 0: vectorised
        dst[c] = g * lo[c] + f * hi[c]
