"""Per-pixel helpers of the renderer (float32 in, float32 out).

``wrap``: coordinates into a tiled texture. ``footprint``: a pixel's extent in a screen-space
quantity (road offset, arc length), from its screen-space derivatives. ``box`` and ``dash``:
the share of a pixel's footprint covered by a band (a lane marking, the asphalt) or by the
dashes of the centre line, i.e. box-filtered coverage, so edges do not shimmer.
"""

from __future__ import annotations

import numpy as np

from steerlab.sim import road as rd

_F32 = np.float32


def wrap(a: np.ndarray, period: int) -> np.ndarray:
    """``a mod period`` for float32 arrays (much faster than ``np.mod``)."""
    p = _F32(period)
    return a - np.floor(a * _F32(1.0 / period)) * p


def footprint(a: np.ndarray) -> np.ndarray:
    """|da/du| + |da/dv| by central differences (one-sided at the borders), at least 1 mm."""
    g = np.empty_like(a)
    half = _F32(0.5)
    if a.shape[1] >= 3:
        g[:, 1:-1] = np.abs(a[:, 2:] - a[:, :-2]) * half
        g[:, 0] = np.abs(a[:, 1] - a[:, 0])
        g[:, -1] = np.abs(a[:, -1] - a[:, -2])
    else:
        g[:] = 0
    if a.shape[0] >= 3:
        g[1:-1] += np.abs(a[2:] - a[:-2]) * half
        g[0] += np.abs(a[1] - a[0])
        g[-1] += np.abs(a[-1] - a[-2])
    return np.clip(g, _F32(1e-3), _F32(100.0), out=g)


def box(x: np.ndarray, half: np.ndarray, inv: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Fraction of the pixel footprint ``[x - half, x + half]`` that lies inside ``[lo, hi]``."""
    top = np.minimum(x + half, _F32(hi))
    bot = np.maximum(x - half, _F32(lo))
    return np.maximum(top - bot, _F32(0)) * inv


def dash(s: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Box-filtered coverage of the dash pattern (a dash at the start of every period)."""
    period, length = _F32(rd.DASH_PERIOD_M), _F32(rd.DASH_LENGTH_M)

    def cumulative(t):  # painted length in [0, t]
        k = np.floor(t * (_F32(1) / period))
        return k * length + np.minimum(t - k * period, length)

    return (cumulative(s + half) - cumulative(s - half)) * (_F32(0.5) / half)
