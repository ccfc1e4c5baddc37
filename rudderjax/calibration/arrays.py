"""The samples of a campaign as the padded arrays the compiled residuals and Jacobians take."""

from __future__ import annotations

import numpy as np

from ..campaign import FORCES, Campaign

__all__ = ["bucket", "campaign_arrays", "component_scales"]


def bucket(n: int) -> int:
    """The power of two at or above n (at least 1024): array lengths that share a compilation."""
    return max(1024, 1 << (max(n, 1) - 1).bit_length())


def campaign_arrays(campaign: Campaign, mask, length: int):
    """Operating points, measurements and weights of the samples in ``mask``, padded to ``length``.

    Returns:
        (pts, meas, w, sub): pts (5 x length: u [m/s], v [m/s], r [rad/s], n [1/s], delta [rad]; the
        padding a sample at u = n = 1), meas (3 x length: F_X, F_Y, F_Q, 0 where not measured), w (3 x
        length: 1 where measured, 0 elsewhere and on the padding) and the selected sub-campaign.
    """
    sub = campaign.select(mask)
    pad = length - len(sub)

    def padded(x, fill):
        return np.concatenate([np.asarray(x, float), np.full(pad, fill)])

    pts = np.stack(
        [padded(sub.u, 1.0), padded(sub.v, 0.0), padded(sub.r, 0.0), padded(sub.n, 1.0), padded(np.deg2rad(sub.delta), 0.0)]
    )
    meas = np.stack([padded(getattr(sub, k), np.nan) for k in FORCES])
    w = np.isfinite(meas).astype(float)
    return pts, np.where(np.isfinite(meas), meas, 0.0), w, sub


def component_scales(sub: Campaign) -> np.ndarray:
    """The residual scale of each component: the standard deviation of its measurements (1 where it has fewer than two)."""
    scale = np.asarray([float(np.nanstd(getattr(sub, k))) if np.isfinite(getattr(sub, k)).sum() > 1 else 1.0 for k in FORCES])
    return np.where(scale > 0, scale, 1.0)
