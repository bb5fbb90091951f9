"""Step 1b of Algorithm 1: the second vehicle's path, computed with the first one's and the tether.

A coordinated A* over states ``(follower_state, k)``: the follower at a lattice or
arc state while the leader is at its k-th waypoint. From each state both vehicles
may move (the follower by one of its moves, the leader to waypoint k + 1), or one
of them waits while the other moves. Every transition is accepted only if the
follower's move is collision-free and the tether between the pair is feasible at
its end and midway (within reach, clear of obstacles and the seabed, vehicles apart).
The cost is the transition's duration at the vehicles' top speeds plus a weighted
follower path length, and a comfort term for a tether pulled near its length, so the
result is a fast, short, synchronized pairing in which the leader waits when the
follower cannot keep up, never a tether violation.

The search ends with a checked connection onto the follower's goal. It may come
before the leader's last waypoint: the follower then parks at its goal while the
leader walks on, allowed from the leader waypoint on where every later pair is
feasible with the follower parked. A boat's connection (a Dubins path) competes in
the frontier at its true cost rather than ending the search at once, so a boat that
passed its goal does not loop back onto it when a direct approach exists; and a
boat's last stretch is replaced by one direct connection from an earlier pose where
that is shorter and every pair stays feasible (``_shortcut_to_goal``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coralguide.astar import astar
from coralguide.constraints import TetherConstraint
from coralguide.motion import ArcMotion, GridMotion


@dataclass
class Pairing:
    """Synchronized waypoints of both vehicles.

    ``leader_index[i]`` is the leader waypoint the pair is at in synchronized step i;
    ``follower_points[i]`` the follower's position then. ``follower_geometry[i]`` holds
    the follower's dense points from step i to step i + 1 (end included).
    """

    leader_index: np.ndarray  # (M,) ints, non-decreasing, 0 .. K-1
    follower_points: np.ndarray  # (M, 3)
    follower_geometry: list[np.ndarray]  # M - 1 arrays
    expansions: int


@dataclass(frozen=True)
class PairingSettings:
    path_weight: float = 0.5  # weight of follower path length (in seconds at top speed)
    # Inflation of the heuristic (weighted A*): clearance penalties near a structure
    # make true costs up to 3x the straight-line estimate, and a lower weight floods
    # the region in front of it (bop, ASV first: 771 expansions at 2.0, 126 at 3.0).
    heuristic_weight: float = 3.0
    min_separation_m: float = 1.2  # vehicles' centres never closer (hull + margin)
    # Budget of the coordinated search: per leader waypoint, with a floor. Feasible
    # pairings take a few hundred expansions; an exhausted budget means none exists
    # (the planner then finds out whether the follower's goal is reachable at all).
    expansions_per_waypoint: int = 100
    min_expansions: int = 10_000
    progress_tiebreak: float = 0.1
    # Tether comfort: a pair whose attachment points are further apart than this share
    # of the tether length costs extra, growing to ``comfort_weight`` times the step's
    # duration at the hard limit (``TetherConstraint.max_chord_ratio``). A plan that
    # keeps the cable near its length for long is hard to fly with tracking errors of
    # a few decimetres; where the geometry allows it, the search stays below.
    comfort_chord_ratio: float = 0.85
    comfort_weight: float = 0.0


def pair_follower(
    leader_points: np.ndarray,
    leader_speed_m_s: float,
    follower: GridMotion | ArcMotion,
    follower_start,
    follower_goal: np.ndarray,
    follower_speed_m_s: float,
    tether: TetherConstraint,
    leader_is_asv: bool,
    *,
    follower_goal_yaw_rad: float | None = None,
    settings: PairingSettings = PairingSettings(),
) -> Pairing:
    """Coordinated search of the follower against the leader's waypoints.

    Raises ``SearchFailed`` when no tether-feasible pairing exists.
    """
    lead = np.asarray(leader_points, float)
    last = lead.shape[0] - 1
    seg = np.linalg.norm(np.diff(lead, axis=0), axis=1)
    remaining = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    goal = np.asarray(follower_goal, float)
    goal_list = goal.tolist()
    v1, v2 = leader_speed_m_s, follower_speed_m_s
    w = settings.path_weight
    asv_attach, auv_attach = np.asarray(tether.asv_attach_ned), np.asarray(tether.auv_attach_ned)
    comfort_span = max(tether.max_chord_ratio - settings.comfort_chord_ratio, 1e-6)

    def pairs_ok(lead_pts: np.ndarray, foll_pts: np.ndarray) -> np.ndarray:
        apart = np.linalg.norm(lead_pts - foll_pts, axis=1) >= settings.min_separation_m
        ok = apart.copy()
        if ok.any():
            idx = np.flatnonzero(ok)
            if leader_is_asv:
                ok[idx] = tether.ok(lead_pts[idx], foll_pts[idx])
            else:
                ok[idx] = tether.ok(foll_pts[idx], lead_pts[idx])
        return ok

    end_cache: dict = {}

    def successors(state):
        s2, k = state
        here = follower.position(s2)
        moves = follower.expand(s2)
        m = len(moves.states)
        out = []
        advances = (0, 1) if k < last else (0,)
        # Candidate list: follower moves with the leader waiting or advancing, plus the
        # follower waiting while the leader advances.
        cand_states, lead_end, lead_mid, foll_end, foll_mid, lengths, pens, geoms, dks = ([] for _ in range(9))
        for dk in advances:
            lead_e = lead[k + dk]
            lead_m = 0.5 * (lead[k] + lead_e)
            if m:
                cand_states.extend(moves.states)
                lead_end.append(np.repeat(lead_e[None], m, 0))
                lead_mid.append(np.repeat(lead_m[None], m, 0))
                foll_end.append(moves.ends)
                foll_mid.append(moves.mids)
                lengths.append(moves.lengths)
                pens.append(moves.penalties)
                geoms.extend(moves.geometry)
                dks.extend([dk] * m)
            if dk == 1:
                cand_states.append(s2)
                lead_end.append(lead_e[None])
                lead_mid.append(lead_m[None])
                foll_end.append(here[None])
                foll_mid.append(here[None])
                lengths.append(np.zeros(1))
                pens.append(np.zeros(1))
                geoms.append(here[None])
                dks.append(1)
        if not cand_states:
            return out
        le, lm = np.concatenate(lead_end), np.concatenate(lead_mid)
        fe, fm = np.concatenate(foll_end), np.concatenate(foll_mid)
        dk_arr = np.array(dks)
        # End configurations recur (many parents reach the same (state, k)): cache them.
        # Unknown ends and every midway configuration go to the tether in one batch,
        # since a call's fixed cost dominates at these sizes.
        end_keys = [(follower.key(c), k + int(d)) for c, d in zip(cand_states, dks)]
        known = np.array([end_cache.get(ek) for ek in end_keys], dtype=object)
        unknown = np.flatnonzero(known == None)  # noqa: E711 (element-wise)
        maybe = np.flatnonzero(known != False)  # noqa: E712
        res = pairs_ok(np.concatenate([le[unknown], lm[maybe]]), np.concatenate([fe[unknown], fm[maybe]]))
        end_ok, mid_ok = res[: unknown.size], res[unknown.size :]
        for i, r in zip(unknown.tolist(), end_ok.tolist()):
            end_cache[end_keys[i]] = r
        ok = np.zeros(len(end_keys), bool)
        ok[maybe] = mid_ok
        ok[unknown] &= end_ok
        length2 = np.concatenate(lengths)
        pen2 = np.concatenate(pens)
        length1 = np.where(dk_arr == 1, seg[min(k, last - 1)] if last > 0 else 0.0, 0.0)
        duration = np.maximum(length1 / v1, length2 / v2)
        cost = duration + w * length2 * (1.0 + pen2) / v2
        if settings.comfort_weight > 0.0:
            asv_end, auv_end = (le, fe) if leader_is_asv else (fe, le)
            ratio = np.linalg.norm(auv_end + auv_attach - asv_end - asv_attach, axis=1) / tether.length_m
            excess = np.clip((ratio - settings.comfort_chord_ratio) / comfort_span, 0.0, 1.0)
            cost = cost + settings.comfort_weight * excess**2 * duration
        for i in np.flatnonzero(ok):
            out.append(((cand_states[i], k + int(dk_arr[i])), float(cost[i]), geoms[i]))
        return out

    def heuristic(state) -> float:
        s2, k = state
        d2 = math.dist(follower.position(s2).tolist(), goal_list)
        # The last term breaks the tie between states that differ only in the leader's
        # progress (equal f otherwise whenever the follower is the slower one): without
        # it the search expands every (cell, k) combination of a plateau.
        return settings.heuristic_weight * (max(remaining[k] / v1, d2 / v2) + w * d2 / v2) + settings.progress_tiebreak * remaining[k] / v1

    # The follower may reach its goal before the leader ends: it then waits there while
    # the leader goes on, which is allowed from leader waypoint k on when every later
    # pair (and each move's midpoint) is feasible with the follower parked at its goal.
    parked = np.repeat(goal[None], last + 1, 0)
    park_ok = pairs_ok(lead, parked)
    if last > 0:
        park_ok[:-1] &= pairs_ok(0.5 * (lead[:-1] + lead[1:]), parked[:-1])
    park_from = np.logical_and.accumulate(park_ok[::-1])[::-1]

    shots: dict = {}

    def finish(state):
        s2, k = state
        if not park_from[k]:
            return None
        # The connection depends on the follower's state only, which the search pairs
        # with many leader waypoints in turn.
        fk = follower.key(s2)
        if fk not in shots:
            if isinstance(follower, ArcMotion):
                shots[fk] = follower.connect(s2, goal, follower_goal_yaw_rad, reach_m=8.0 * follower.step)
            else:
                shots[fk] = follower.connect(s2, goal)
        shot = shots[fk]
        if shot is None:
            return None
        length, pts = shot
        lead_rep = np.repeat(lead[k][None], len(pts), 0)
        if not pairs_ok(lead_rep, pts).all():
            return None
        return length / v2 * (1.0 + w) + remaining[k] / v1, (pts, k)

    def key(state):
        return (follower.key(state[0]), state[1])

    result = astar(
        (follower_start, 0),
        successors,
        heuristic,
        is_goal=lambda s: False,
        key=key,
        finish=finish,
        max_expansions=max(settings.min_expansions, settings.expansions_per_waypoint * len(lead)),
        defer_finish=isinstance(follower, ArcMotion),
    )
    states = result.states
    shot_pts, k_done = result.finish_payload
    # The shot ends at the goal with the leader still at waypoint k_done; the leader
    # then walks its remaining waypoints with the follower parked.
    rest = list(range(k_done + 1, last + 1))
    leader_index = [s[1] for s in states] + [k_done] + rest
    follower_pts = [follower.position(s[0]) for s in states] + [goal] * (1 + len(rest))
    geometry = list(result.payloads) + [shot_pts] + [goal[None]] * len(rest)
    pairing = Pairing(
        leader_index=np.array(leader_index),
        follower_points=np.array(follower_pts),
        follower_geometry=geometry,
        expansions=result.expansions,
    )
    if isinstance(follower, ArcMotion):
        pairing = _shortcut_to_goal(pairing, [s[0] for s in states], follower, goal, follower_goal_yaw_rad, lead, pairs_ok)
    return pairing


def _step_lengths(pairing: Pairing) -> np.ndarray:
    return np.array([
        float(np.linalg.norm(np.diff(np.vstack([a[None], g]), axis=0), axis=1).sum())
        for a, g in zip(pairing.follower_points[:-1], pairing.follower_geometry)
    ])


def _shortcut_to_goal(pairing: Pairing, poses: list, follower: ArcMotion, goal: np.ndarray, goal_yaw_rad: float | None, lead: np.ndarray, pairs_ok) -> Pairing:
    """The boat's path with its last stretch replaced by one direct Dubins connection onto
    the goal where that is shorter and keeps every pair feasible.

    The lattice search reaches the goal's neighbourhood greedily; where its last moves
    overshoot and loop back (a boat cannot stop beside its goal and turn on the spot),
    a connection from an earlier pose is often shorter. The follower then covers the
    connection over the same synchronized steps, at the same share of the remaining
    length per step as before (a wait stays a wait), and every pair (and each step's
    midpoint) is checked with the tether again.
    """
    lengths = _step_lengths(pairing)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    remaining = cum[-1] - cum
    pts = pairing.follower_points
    bound = remaining[: len(poses)] - np.linalg.norm(pts[: len(poses), :2] - goal[:2], axis=1)
    best_saving, best = 0.1, None
    for i in np.argsort(-bound).tolist():
        if bound[i] <= best_saving:
            break
        shot = follower.connect(poses[i], goal, goal_yaw_rad)
        if shot is None or remaining[i] - shot[0] <= best_saving:
            continue
        line = np.vstack([pts[i][None], shot[1]])
        line_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
        frac = (cum[i:] - cum[i]) / max(remaining[i], 1e-12)
        at = np.column_stack([np.interp(frac * line_s[-1], line_s, line[:, a]) for a in range(3)])
        mid_frac = 0.5 * (frac[:-1] + frac[1:])
        mids = np.column_stack([np.interp(mid_frac * line_s[-1], line_s, line[:, a]) for a in range(3)])
        k = pairing.leader_index[i:]
        lead_mid = 0.5 * (lead[k[:-1]] + lead[k[1:]])
        if pairs_ok(np.concatenate([lead[k], lead_mid]), np.concatenate([at, mids])).all():
            best_saving, best = remaining[i] - shot[0], (i, line, line_s, frac * line_s[-1], at)
    if best is None:
        return pairing
    i, line, line_s, at_s, at = best
    geometry = list(pairing.follower_geometry[:i])
    for a, b in zip(at_s[:-1], at_s[1:]):
        inside = line[(line_s > a + 1e-9) & (line_s < b - 1e-9)]
        end = np.array([[np.interp(b, line_s, line[:, c]) for c in range(3)]])
        geometry.append(np.vstack([inside, end]))
    points = np.vstack([pairing.follower_points[:i], at])
    points[-1] = goal
    geometry[-1][-1] = goal
    return Pairing(pairing.leader_index, points, geometry, pairing.expansions)
