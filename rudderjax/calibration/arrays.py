"""The samples of a campaign as the padded arrays the compiled residuals and Jacobians take."""

from __future__ import annotations

import numpy as np

from ..campaign import Campaign

__all__ = ["bucket", "campaign_arrays", "component_scales"]


def bucket(n: int) -> int:
    """The power of two at or above n (at least 1024): array lengths that share a compilation."""
    return max(1024, 1 << (max(n, 1) - 1).bit_length())


def campaign_arrays(campaign: Campaign, mask, length: int):
    """Operating points, measurements and weights of the samples in ``mask``, padded to ``length``.

    Returns:
        (pts, meas, w, sub): pts (5 x length: u [m/s], v [m/s], r [rad/s], n [1/s], delta [rad]; the
        padding a sample at u = n = 1; a sixth row, the angle that turns ship axes into each sample's
        measured frame, :meth:`Campaign.frame_angle`, where some were measured in rudder axes), meas (3 x
        length: the measured rows, :meth:`Campaign.rows`, 0 where not measured), w (3 x length: 1 where
        measured, 0 elsewhere and on the padding) and the selected sub-campaign.
    """
    sub = campaign.select(mask)
    pad = length - len(sub)

    def padded(x, fill):
        return np.concatenate([np.asarray(x, float), np.full(pad, fill)])

    rows = [padded(sub.u, 1.0), padded(sub.v, 0.0), padded(sub.r, 0.0), padded(sub.n, 1.0), padded(np.deg2rad(sub.delta), 0.0)]
    if (campaign.frame == "rudder").any():  # the whole campaign's frames: its subsets share a compilation
        rows.append(padded(sub.frame_angle(), 0.0))
    pts = np.stack(rows)
    meas = np.stack([padded(m, np.nan) for m in sub.rows()])
    w = np.isfinite(meas).astype(float)
    return pts, np.where(np.isfinite(meas), meas, 0.0), w, sub


def component_scales(sub: Campaign) -> np.ndarray:
    """The residual scale of each measured row (:meth:`Campaign.rows`): the standard deviation of its
    measurements (1 where it has fewer than two)."""
    scale = np.asarray([float(np.nanstd(m)) if np.isfinite(m).sum() > 1 else 1.0 for m in sub.rows()])
    return np.where(scale > 0, scale, 1.0)
