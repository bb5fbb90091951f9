"""The safety constraints every plan must hold, as vectorised predicates.

``VehicleConstraint`` keeps a vehicle inside the bounds and its body clear of
obstacles and the seabed; ``TetherConstraint`` keeps the pair within reach of the
tether (with a margin) and the hanging catenary clear of obstacles and the seabed.
The planner's searches, the scenario validation and the plan checker all ask these
same two objects, so "feasible" means one thing everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coralguide.obstacles import FloatArray
from coralguide.tether import CatenaryBatch, catenary_batch
from coralguide.uncertainty import UncertaintyBudget
from coralguide.world import World


@dataclass(frozen=True)
class VehicleConstraint:
    """A vehicle as a sphere of ``radius_m`` that must stay ``clearance_m`` further clear.

    ``required_m`` = radius + clearance is the smallest world clearance the planner
    accepts for the vehicle's reference point.
    """

    world: World
    radius_m: float
    clearance_m: float
    surface: bool = False

    @property
    def required_m(self) -> float:
        return self.radius_m + self.clearance_m

    def clearance(self, points: FloatArray, cutoff_m: float = np.inf) -> FloatArray:
        """World clearance of the reference points (obstacles and seabed)."""
        return self.world.clearance(points, cutoff_m)

    def ok(self, points: FloatArray, extra_m: float = 0.0) -> NDArray[np.bool_]:
        """Inside the bounds and at least ``required_m + extra_m`` clear."""
        p = np.asarray(points, float)
        inside = self.world.bounds.contains(p, margin_m=self.radius_m)
        need = self.required_m + extra_m
        return inside & (self.clearance(p, cutoff_m=need + 1.0) >= need)


@dataclass(frozen=True)
class TetherConstraint:
    """Tether of ``length_m`` between the ASV and AUV attachment points.

    A pair is feasible when the attachment points are at most ``max_chord_ratio *
    length_m`` apart (slack in reserve) and every lumped point of the catenary is
    ``clearance_m`` clear of obstacles and the seabed. ``clearance_m`` should include
    half the lumped-point spacing so that the segments between points are clear too.
    """

    world: World
    length_m: float
    asv_attach_ned: tuple[float, float, float]
    auv_attach_ned: tuple[float, float, float]
    clearance_m: float = 0.1
    n_points: int = 32
    max_chord_ratio: float = 0.95
    budget: UncertaintyBudget | None = None

    @property
    def budgeted(self) -> bool:
        return self.budget is not None and not self.budget.is_zero

    @property
    def point_spacing_m(self) -> float:
        return self.length_m / (self.n_points - 1)

    def shapes(self, asv_ned: FloatArray, auv_ned: FloatArray) -> CatenaryBatch:
        """Catenaries for (M, 3) ASV and AUV reference positions."""
        a = np.atleast_2d(np.asarray(asv_ned, float)) + np.asarray(self.asv_attach_ned)
        b = np.atleast_2d(np.asarray(auv_ned, float)) + np.asarray(self.auv_attach_ned)
        return catenary_batch(a, b, self.length_m, self.n_points)

    def chord_ok(self, asv_ned: FloatArray, auv_ned: FloatArray) -> NDArray[np.bool_]:
        a = np.atleast_2d(np.asarray(asv_ned, float)) + np.asarray(self.asv_attach_ned)
        b = np.atleast_2d(np.asarray(auv_ned, float)) + np.asarray(self.auv_attach_ned)
        if self.budgeted:
            assert self.budget is not None
            # The budget's along-chord margin and the planner's reserve, in quadrature.
            reserve = (1.0 - self.max_chord_ratio) * self.length_m
            return self.budget.budgeted_chord_m(b - a, reserve_m=reserve) <= self.length_m
        return np.linalg.norm(b - a, axis=-1) <= self.max_chord_ratio * self.length_m

    def clearance(self, asv_ned: FloatArray, auv_ned: FloatArray) -> FloatArray:
        """(M,) smallest world clearance along each tether (lumped points)."""
        shapes = self.shapes(asv_ned, auv_ned)
        # Skip the two end points: they sit on the vehicles, whose own clearance is
        # checked by the vehicle constraint.
        inner = shapes.points[:, 1:-1]
        need = self.clearance_m + 1.0
        if self.budgeted:
            margins = self._point_margins()
            return (self.world.clearance(inner, cutoff_m=need + float(margins.max())) - margins).min(axis=-1)
        return self.world.clearance(inner, cutoff_m=need).min(axis=-1)

    @property
    def margin_slope(self) -> float:
        """Largest change of a lumped point's budget margin per metre of cable: the margin
        k |((1 - f) a, f b)| changes with f by at most k |(a, b)| (Cauchy-Schwarz)."""
        assert self.budget is not None
        b = self.budget
        return b.k * float(np.hypot(b.asv_sigma_h_m, max(b.auv_sigma_h_m, b.auv_sigma_v_m))) / self.length_m

    def _point_margins(self) -> np.ndarray:
        """(n_points - 2,) the budget's extra clearance of each inner lumped point."""
        assert self.budget is not None
        return self.budget.tether_point_margins_m(self.n_points)[1:-1]

    def ok(self, asv_ned: FloatArray, auv_ned: FloatArray, extra_m: float = 0.0) -> NDArray[np.bool_]:
        """Feasible pairs: within reach and clear along the whole cable.

        The same answer as comparing ``clearance`` with the requirement, read in two
        steps: every fourth lumped point first (clearance is 1-Lipschitz and every other
        point is within two spacings of one of those, so a cable clear of the
        requirement by two spacings there is clear, and one too close there is not),
        then every point only of the cables in between. With a budget, each point's margin
        is subtracted from its clearance; a margin changes by at most k sqrt(s_asv^2 + s_auv^2)
        over the cable's length (``margin_slope``), which widens the band by that share.
        """
        asv = np.atleast_2d(np.asarray(asv_ned, float))
        auv = np.atleast_2d(np.asarray(auv_ned, float))
        result = self.chord_ok(asv, auv)
        if not result.any():
            return result
        idx = np.flatnonzero(result)
        inner = self.shapes(asv[idx], auv[idx]).points[:, 1:-1]
        need = self.clearance_m + extra_m
        band = 2.0 * self.point_spacing_m
        coarse_idx = np.unique(np.concatenate([np.arange(0, inner.shape[1], 4), [inner.shape[1] - 1]]))
        if self.budgeted:
            margins = self._point_margins()
            top = float(margins.max())
            band *= 1.0 + self.margin_slope
            coarse = (self.world.clearance(inner[:, coarse_idx], cutoff_m=need + band + top + 1.0) - margins[coarse_idx]).min(axis=-1)
            good = coarse >= need
            unsure = np.flatnonzero(good & (coarse - band < need))
            if unsure.size:
                good[unsure] = (self.world.clearance(inner[unsure], cutoff_m=need + top + 1.0) - margins).min(axis=-1) >= need
            result[idx] = good
            return result
        coarse = self.world.clearance(inner[:, coarse_idx], cutoff_m=need + band + 1.0).min(axis=-1)
        good = coarse >= need
        unsure = np.flatnonzero(good & (coarse - band < need))
        if unsure.size:
            good[unsure] = self.world.clearance(inner[unsure], cutoff_m=need + 1.0).min(axis=-1) >= need
        result[idx] = good
        return result
