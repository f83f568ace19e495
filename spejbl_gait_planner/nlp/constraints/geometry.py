"""Geometric families: feet and legs apart, swing clearance, forward progress.

Eq. (20) in double support and the lateral gaps in single support; every row is a distance
margin in cm (``MarginFamily``).
"""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.nlp.terms import family_output, MarginFamily


class DoubleSupportFootGap(MarginFamily):
    """(20) the inner heel and toe of the left sole stay at y >= a in double support.

    Bound ``double_support_foot_gap`` [m], 0.5 mm wider inside the optimiser.
    """

    name, unit = "double_support_foot_gap", "m"
    tightenings = {"double_support_foot_gap": (1.0, 0.0005)}

    def _margins(self, ev, ctx):
        inner = ev.swing_corners[0, [1, 2], 1]  # toe_right and heel_right at t = 0
        return inner - self.bound(ctx, "double_support_foot_gap")

    def jacobian(self, ev, ctx, d, out=None):
        out = family_output(out, 2)
        np.multiply(d.swing_corners[0, [1, 2], 1], 1.0 / self.scale(ctx), out=out)
        return out


class LegCollision(MarginFamily):
    """Single support: swing sole, knees and ankles keep lateral gaps to the stance leg.

    Bounds ``swing_foot_gap`` (the swing sole's inner corners at y >= gap) and ``leg_gap``
    (knees and ankles) [m], each 1 mm wider inside the optimiser.
    """

    name, unit = "leg_collision", "m"
    tightenings = {"swing_foot_gap": (1.0, 0.001), "leg_gap": (1.0, 0.001)}

    def _margins(self, ev, ctx):
        foot_gap, leg_gap = self.bound(ctx, "swing_foot_gap"), self.bound(ctx, "leg_gap")
        sole = ev.swing_corners[:, [1, 2], 1].ravel() - foot_gap
        knee = ev.points["l_knee"][:, 1] - ev.points["r_knee"][:, 1] - leg_gap
        ankle = ev.points["l_ankle"][:, 1] - ev.points["r_ankle"][:, 1] - leg_gap
        return np.concatenate([sole, knee, ankle])

    def jacobian(self, ev, ctx, d, out=None):
        count = ev.times.size
        out = family_output(out, 4 * count)
        scale = 1.0 / self.scale(ctx)
        np.multiply(d.swing_corners[:, [1, 2], 1], scale,
                    out=out[:2 * count].reshape(count, 2, -1))
        for block, (left, right) in enumerate((("l_knee", "r_knee"), ("l_ankle", "r_ankle"))):
            rows = out[(2 + block) * count:(3 + block) * count]
            np.subtract(d.points[left][:, 1], d.points[right][:, 1], out=rows)
            rows *= scale
        return out


class SwingClearance(MarginFamily):
    """Single support: the four swing-sole corners stay above h sin^3(pi t / Ts).

    The cubic start and end let a sole that lifts off (or lands) with zero normal velocity
    satisfy the profile for any positive normal acceleration. Bound ``clearance_height``
    h [m], 10 % + 0.5 mm higher inside the optimiser.
    """

    name, unit = "clearance", "m"
    tightenings = {"clearance_height": (1.1, 0.0005)}

    def __init__(self) -> None:
        self._grid: tuple | None = None  # (times, duration, height, inside, profile)

    def _profile(self, ev, ctx) -> tuple[np.ndarray, np.ndarray]:
        """Return the inner samples (mask) and the profile there [m] (kept per grid)."""
        duration, height = ev.half_step.duration, self.bound(ctx, "clearance_height")
        grid = self._grid
        if grid is None or grid[0] is not ev.times or grid[1:3] != (duration, height):
            times = ev.times
            inside = (times > 1e-12) & (times < duration - 1e-12)
            profile = height * np.sin(np.pi * times[inside] / duration)**3
            grid = self._grid = (times, duration, height, inside, profile[:, None])
        return grid[3], grid[4]

    def _margins(self, ev, ctx):
        inside, profile = self._profile(ev, ctx)
        return (ev.swing_corners[inside, :, 2] - profile).ravel()

    def jacobian(self, ev, ctx, d, out=None):
        corners = d.swing_corners[self._profile(ev, ctx)[0], :, 2]
        out = family_output(out, corners.shape[0] * corners.shape[1])
        np.multiply(corners, 1.0 / self.scale(ctx), out=out.reshape(corners.shape))
        return out


class ForwardProgress(MarginFamily):
    """The new stance sole lands ahead: its x in r_sole >= ``min_forward_step`` [m]."""

    name, unit = "forward_progress", "m"

    def _margins(self, ev, ctx):
        return np.array([ev.half_step.step[0, 3] - self.bound(ctx, "min_forward_step")])

    def jacobian(self, ev, ctx, d, out=None):
        out = family_output(out, 1)
        np.multiply(d.step[0], 1.0 / self.scale(ctx), out=out[0])
        return out
