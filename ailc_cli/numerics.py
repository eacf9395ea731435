"""Small numeric helpers shared by every layer (a base module: numpy only).

:func:`per_joint` reads the config's "one number for all joints, or one per
joint" values; its check is :func:`ailc_cli.config.diagnostics.check_per_joint`.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def per_joint(value: Any, n: int) -> np.ndarray:
    """A per-joint config value (one number for all joints, or n numbers) as an (n,) float array."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float).reshape(-1), (n,)).copy())
