"""``optimal``: the fewest relocations that free the target, under the straight-approach model.

The model is the one of :mod:`tamp.task.geometry` (open C-space intervals with the 90 deg clamp,
the wall window, the workspace cone, free sets of positive width). A relocated object leaves the
shelf, and must itself be accessible when its turn comes, given the objects still present; the
target stays in place until the end and blocks like any other object. Accessibility is monotone
(removing objects only frees directions), so a removal set S is executable iff greedily removing
any currently accessible member of S empties it, and the answer is the smallest executable S
after which the target is accessible.

Search
------
For object b, the endpoints of every obstacle interval cut its open window into *elementary
segments*; all directions inside one segment are blocked by the same objects, its *mask*. A
direction of b is usable at b's turn iff every object of its mask has left before b. The search
state is a set Q of objects that must leave (a subset of every solution below it) and a set C of
*committed* objects, each of which has chosen the segment it will leave through (its mask was
added to Q). R, the objects already removed, is the greedy closure of Q: the largest executable
subset of Q, which is unique because executable sets are closed under union. A node

1. removes greedily every accessible member of Q (they must leave anyway, and removing early
   never hurts: monotonicity);
2. stops with S = R if the target is accessible;
3. otherwise picks the uncommitted, inaccessible member of Q (or the target) with the fewest
   candidate masks, and branches on them: Q grows by the mask minus R, the object is committed.
   A node whose members are all committed and inaccessible is a dead end (a cycle).

A first depth-first run with no bound (branches tried fewest-new-objects first) finds a plan
quickly. Each further run bounds |Q| by one less than the best plan so far, until a run fails
(the best plan is optimal) or the best plan meets the target's own lower bound. A failure under a
bound is memoised for every smaller bound, so only the last run searches exhaustively.

Why this is exact (up to the degeneracy noted below). Take an optimal S with an execution order,
and for each member b the segment holding the direction b uses at its turn; its mask has left
before b. Following, at every node, the branch of that segment keeps Q a subset of S (so the
bound never cuts it). It never dead-ends: let b* be the member of Q \\ R that S removes first.
Its committed mask, minus what was removed when it was committed, lies in Q and leaves before b*
in S, so it lies in R (b* is the first of Q \\ R); its segment is therefore free now and b* is
accessible, contradicting the dead end. If Q \\ R is empty the target's committed mask lies in
R and the target is accessible. Every bound below prunes only states that no such branch visits:

* **candidate masks** of an object are the minimal masks of its segments (a superset mask can
  only ask for more), without any mask holding the target (it never leaves before the others)
  or a *doomed* object;
* **doomed** objects can never leave: the walls close their cone, or every segment of theirs
  needs the target or a doomed object (a fixed point). Objects no candidate mask reaches from
  the target are never examined at all, so the search cost depends on the target's
  neighbourhood, not on N;
* **lower bound** of a node: every open object (uncommitted, inaccessible) must bring at least
  its cheapest branch's new objects into Q on the way to S, and open objects whose branches
  share no new object bring disjoint ones, so |Q| plus those minima (summed over a greedy
  family of such objects) is a lower bound;
* **memo**: the future of a node depends only on (Q, C \\ R), so a pair that failed under bound k
  fails under every smaller bound.

Degeneracy: segments narrower than :data:`~tamp.task.geometry.MIN_FREE_WIDTH` are not
branched on, as in :func:`~tamp.task.sweep.min_blockers`. A free set made only of such slivers
(interval endpoints of distinct obstacles within 1e-9 rad of each other) could be missed; every
reported plan is still valid, because accessibility itself is tested exactly (equivalently to
:func:`~tamp.task.geometry.is_accessible`) and every pick is re-validated by
:func:`~tamp.task.picks.pick`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np

from tamp.core.hand import HandModel
from tamp.scene import Scene
from tamp.task.geometry import (
    MIN_FREE_WIDTH,
    Layout,
    fixed_intervals,
    layout_for,
    obstacle_intervals,
    open_window,
)
from tamp.task.hand import DISC
from tamp.task.picks import pick
from tamp.task.plan import Plan

logger = logging.getLogger(__name__)

METHOD = "optimal"
#: Deepest search path (committed objects), well inside Python's default recursion limit; a
#: scene needing more is treated like an exhausted budget.
_MAX_DEPTH = 800


@dataclass(frozen=True)
class OptimalOptions:
    """Options of :func:`plan_optimal`.

    Attributes
    ----------
    max_expansions : int
        Safety budget: search nodes expanded over the whole plan (about 0.05-0.6 ms each). The
        paper's scenes at N = 20 need at most about a hundred, and scenes with 100 objects in a
        1.1 m x 1.1 m area up to about 20,000, so the default only binds on scenes needing
        dozens of relocations. When it is hit the planner stops and returns the best
        plan found so far, with ``extras["exact"] = False``; if it had found none yet, the plan
        is infeasible with a reason saying the budget ran out (not a proof of infeasibility).
    doom_horizon : int
        How many objects, nearest the target in the blocking relation, are analysed up front
        for being unable ever to leave. Speed only: the relocation count is exact for any
        value (with a small horizon an infeasibility reason may be less specific).
    """

    max_expansions: int = 50_000
    doom_horizon: int = 64

    def __post_init__(self) -> None:
        if self.max_expansions < 1:
            raise ValueError(f"max_expansions must be positive, got {self.max_expansions}")
        if self.doom_horizon < 1:
            raise ValueError(f"doom_horizon must be positive, got {self.doom_horizon}")


class _BudgetExhausted(Exception):
    pass


@dataclass(frozen=True)
class _Segments:
    """The elementary segments of one object's open window, all other objects present.

    Attributes
    ----------
    cuts : tuple[float, ...]
        Segment boundaries (approach frame, rad), increasing; segment k is (cuts[k], cuts[k+1]).
    masks : tuple[int, ...]
        Bitmask of the objects whose open interval covers segment k.
    wide_masks : tuple[int, ...]
        Distinct minimal masks of the segments wider than ``MIN_FREE_WIDTH``.
    trapped : bool
        The walls and the cone leave no direction at all.
    neighbours : int
        Bitmask of every object whose interval meets the window: the only ones that matter.
    slivers : bool
        Some segment is narrower than ``MIN_FREE_WIDTH`` (it may join a wider free run).
    """

    cuts: tuple[float, ...]
    masks: tuple[int, ...]
    wide_masks: tuple[int, ...]
    trapped: bool
    neighbours: int = 0
    slivers: bool = False


def _minimal(masks: list[int] | set[int]) -> list[int]:
    """The inclusion-minimal masks, sorted by (size, value) for a deterministic branch order."""
    ordered = sorted(set(masks), key=lambda m: (m.bit_count(), m))
    kept: list[int] = []
    for m in ordered:
        if not any(k & m == k for k in kept):
            kept.append(m)
    return kept


def _slide_masks(layout: Layout, i: int) -> list[int]:
    """One bitmask of blockers per slide-and-pull candidate of object i (none without slides)."""
    if not layout.hand.slide:
        return []
    blocked = layout.slide_table(i).blocked
    if layout.n <= 62:  # exact in int64
        masks = blocked.astype(np.int64) @ (np.int64(1) << np.arange(layout.n, dtype=np.int64))
        return sorted(set(masks.tolist()))  # identical blocker sets are one way out
    rows = np.unique(blocked, axis=0)
    return [sum(1 << j for j in np.flatnonzero(row).tolist()) for row in rows]


def _segments(layout: Layout, i: int, all_present: np.ndarray) -> _Segments:
    lo, hi = open_window(layout, i)
    slides = _slide_masks(layout, i)
    neighbours = 0
    for m in slides:
        neighbours |= m
    if hi - lo <= MIN_FREE_WIDTH:
        if slides:
            return _Segments(cuts=(), masks=(), wide_masks=tuple(_minimal(slides)),
                             trapped=False, neighbours=neighbours)
        return _Segments(cuts=(), masks=(), wide_masks=(), trapped=True)
    owners, beta, gamma, _ = obstacle_intervals(layout, i, all_present)
    # the directions out of the arm's reach: one more owner, n, that is never removed
    fixed_starts, fixed_ends = fixed_intervals(layout, i)
    fixed_bit = 1 << layout.n
    owners = np.concatenate([owners, np.full(fixed_starts.size, layout.n, dtype=owners.dtype)])
    starts = np.concatenate([beta - gamma, fixed_starts])
    ends = np.concatenate([beta + gamma, fixed_ends])
    inside = (ends > lo) & (starts < hi)
    owners = owners[inside]
    starts, ends = np.clip(starts[inside], lo, hi), np.clip(ends[inside], lo, hi)
    # Clipped endpoints are cut values themselves, so searchsorted finds them exactly.
    cuts = np.unique(np.concatenate(([lo, hi], starts, ends)))
    toggles = [0] * len(cuts)
    for j, a, z in zip(owners.tolist(), np.searchsorted(cuts, starts).tolist(),
                       np.searchsorted(cuts, ends).tolist(), strict=True):
        toggles[a] ^= 1 << j
        toggles[z] ^= 1 << j
    masks, mask = [], 0
    for k in range(len(cuts) - 1):
        mask ^= toggles[k]
        masks.append(mask)
    is_wide = (np.diff(cuts) > MIN_FREE_WIDTH).tolist()
    # Neighbouring masks differ at their shared cut; a wide segment next to a wide one with a
    # strictly smaller mask is dominated, which leaves only the valleys for _minimal.
    wide = []
    for k, m in enumerate(masks):
        if not is_wide[k]:
            continue
        if k > 0 and is_wide[k - 1] and masks[k - 1] & m == masks[k - 1]:
            continue
        if k + 1 < len(masks) and is_wide[k + 1] and masks[k + 1] & m == masks[k + 1]:
            continue
        wide.append(m)
    wide = [m for m in wide if not m & fixed_bit]  # out of reach whatever is removed
    # a slide-and-pull is one more way out, blocked by its own fixed set of objects
    wide.extend(slides)
    for j in owners.tolist():
        neighbours |= 1 << j
    neighbours &= ~fixed_bit
    return _Segments(cuts=tuple(cuts.tolist()), masks=tuple(masks),
                     wide_masks=tuple(_minimal(wide)), trapped=not wide, neighbours=neighbours,
                     slivers=not all(is_wide))


def _free_run(seg: _Segments, removed: int) -> bool:
    """True if consecutive segments whose masks have all left span more than MIN_FREE_WIDTH.

    Such a run is a gap between present intervals (its ends are endpoints of present intervals
    or of the window), measured exactly as ``free_intervals`` measures it.
    """
    run_start = None
    cuts = seg.cuts
    for k, m in enumerate(seg.masks):
        if m & ~removed:
            run_start = None
            continue
        if run_start is None:
            run_start = cuts[k]
        if cuts[k + 1] - run_start > MIN_FREE_WIDTH:
            return True
    return False


def _bits(mask: int) -> list[int]:
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return out


class _Search:
    """Depth-first branch-and-bound over (Q, C); see the module docstring."""

    def __init__(self, layout: Layout, budget: int, horizon: int) -> None:
        self.layout = layout
        self.t = layout.target
        self.t_bit = 1 << layout.target
        self.budget = budget
        self.expansions = 0
        self._all_present = layout.all_present()
        if layout.hand.slide:
            layout.build_slide_tables(range(layout.n))  # the search reaches most objects
        self._segments: dict[int, _Segments] = {}
        self._accessible: dict[tuple[int, int], bool] = {}
        self._failed: dict[tuple[int, int], int] = {}
        self._candidates: dict[int, tuple[int, ...]] = {}
        self.doomed = self._find_doomed(horizon)

    # ------------------------------------------------------------ geometry
    def segments(self, i: int) -> _Segments:
        seg = self._segments.get(i)
        if seg is None:
            seg = self._segments[i] = _segments(self.layout, i, self._all_present)
        return seg

    def accessible(self, i: int, removed: int) -> bool:
        """Exactly :func:`geometry.is_accessible` with the objects of ``removed`` gone."""
        seg = self.segments(i)
        # A free wide segment exists iff one of the minimal wide masks has left.
        for m in seg.wide_masks:
            if not m & ~removed:
                return True
        if not seg.slivers:
            return False
        key = (i, removed & seg.neighbours)
        hit = self._accessible.get(key)
        if hit is None:
            hit = self._accessible[key] = _free_run(seg, removed)
        return hit

    def _find_doomed(self, horizon: int) -> int:
        """Objects that can never leave, among the ``horizon`` objects first reached from the
        target through candidate masks (breadth first).

        A least fixed point: trapped objects, then objects all of whose segments need the target
        or a doomed object. Objects beyond the horizon are assumed able to leave; a smaller
        doomed set only prunes less, it never changes the answer.
        """
        t = self.t
        reach, seen, head = [t], {t}, 0
        while head < len(reach) and len(reach) < horizon:
            i = reach[head]
            head += 1
            union = 0
            for m in self.segments(i).wide_masks:
                if i == t or not m & self.t_bit:
                    union |= m
            for j in _bits(union):
                if j not in seen and len(reach) < horizon:
                    seen.add(j)
                    reach.append(j)
        doomed = 0
        changed = True
        while changed:
            changed = False
            for i in reach[1:]:
                if doomed >> i & 1:
                    continue
                seg = self.segments(i)
                bad = doomed | self.t_bit
                if seg.trapped or all(m & bad for m in seg.wide_masks):
                    doomed |= 1 << i
                    changed = True
        return doomed

    def candidates(self, i: int) -> tuple[int, ...]:
        """Minimal masks object i may leave through: none holds a doomed object, nor the target
        unless i is the target."""
        cands = self._candidates.get(i)
        if cands is None:
            bad = self.doomed | (0 if i == self.t else self.t_bit)
            cands = tuple(m for m in self.segments(i).wide_masks if not m & bad)
            self._candidates[i] = cands
        return cands

    # -------------------------------------------------------------- search
    def lower_bound(self) -> int | None:
        """Fewest objects any solution removes for the target alone; None if it cannot leave."""
        cands = self.candidates(self.t)
        return min(m.bit_count() for m in cands) if cands else None

    def solve(self, bound: int) -> tuple[list[int], dict[int, int]] | None:
        """A solution removing at most ``bound`` objects (order, committer), or None."""
        return self._expand(0, 0, 0, 0, [], {}, bound)

    def _close(self, q: int, removed: int, fresh: int, order: list[int]) -> int:
        """Remove greedily every accessible member of Q; only ``fresh`` members can have become
        accessible since the parent node closed, until something leaves."""
        pending = q & ~removed
        check = fresh & pending
        while check:
            progress = False
            for b in _bits(check):
                if self.accessible(b, removed):
                    removed |= 1 << b
                    pending &= ~(1 << b)
                    order.append(b)
                    progress = True
            check = pending if progress else 0
        return removed

    def _branches(self, b: int, q: int, removed: int, room: int) -> list[tuple[int, int]]:
        """Candidate masks of b, minus the removed objects, adding at most ``room`` objects to Q.

        Returns (added, mask) pairs, fewest added first: the first solution found is then
        usually optimal. A mask whose new part is within the room keeps its dominators in.
        """
        gone = ~removed
        within = []
        for m in self.candidates(b):
            m &= gone
            k = (m & ~q).bit_count()
            if k <= room:
                within.append((k, m))
        masks = _minimal([m for _, m in within])
        return sorted(((m & ~q).bit_count(), m) for m in masks)

    def _choose(self, q: int, committed: int, removed: int, bound: int
                ) -> tuple[int, list[int]] | None:
        """The open object with the fewest branches, and its branches; None to prune.

        Open objects are the uncommitted, inaccessible members of Q and the target until it is
        committed. None when there is none (every member waits on another: a cycle), when one has
        no branch, or when the lower bound breaks the bound: each open object must bring at least
        its cheapest branch's new objects into Q, and objects whose branches share no new object
        bring disjoint ones, so their minima add up.
        """
        open_objects = _bits(q & ~removed & ~committed)
        if not committed & self.t_bit:
            open_objects.append(self.t)
        room = bound - q.bit_count()
        options = []
        for b in open_objects:
            branches = self._branches(b, q, removed, room)
            if not branches:
                return None
            reach = 0
            for _, m in branches:
                reach |= m
            options.append((branches[0][0], reach & ~q, b, branches))
        if not options:
            return None
        options.sort(key=lambda o: -o[0])
        need, used = 0, 0
        for cheapest, reach, _, _ in options:
            if not reach & used:
                need += cheapest
                used |= reach
        if need > room:
            return None
        _, _, b, branches = min(options, key=lambda o: (len(o[3]), o[2]))
        return b, [m for _, m in branches]

    def _expand(self, q: int, committed: int, removed: int, fresh: int, order: list[int],
                committer: dict[int, int], bound: int) -> tuple[list[int], dict[int, int]] | None:
        self.expansions += 1
        # Each level commits one object; stay clear of Python's recursion limit.
        if self.expansions > self.budget or committed.bit_count() > _MAX_DEPTH:
            raise _BudgetExhausted
        order = list(order)
        removed = self._close(q, removed, fresh, order)
        if self.accessible(self.t, removed):
            return order, committer
        key = (q, committed & ~removed)
        if self._failed.get(key, -1) >= bound:
            return None
        choice = self._choose(q, committed, removed, bound)
        if choice is not None:
            b, branches = choice
            for m in branches:
                added = m & ~q
                child_committer = dict(committer)
                for j in _bits(added):
                    child_committer[j] = b
                found = self._expand(q | added, committed | (1 << b), removed, added, order,
                                     child_committer, bound)
                if found is not None:
                    return found
        self._failed[key] = max(bound, self._failed.get(key, -1))
        return None


def _parents(order: list[int], committer: dict[int, int], target: int) -> dict[int, int]:
    """Map each relocated object to the relocated object (or target) it made room for.

    An object may have been added for an object that, in the end, left without needing it
    committed-through; walking up the committers always ends at the target.
    """
    relocated = set(order)
    parents = {}
    for i in order:
        p = committer[i]
        while p != target and p not in relocated:
            p = committer[p]
        parents[i] = p
    return parents


def plan_optimal(scene: Scene, options: OptimalOptions = OptimalOptions(), *,
                 layout: Layout | None = None, hand: HandModel = DISC) -> Plan:
    """Fewest relocations that make the target accessible, each relocation possible in turn.

    Parameters
    ----------
    scene : Scene
    options : OptimalOptions

    Returns
    -------
    Plan
        ``method="optimal"``; decisions in physical order ending with the target, each pulled
        out along its free direction closest to theta = 0. ``Decision.parent`` is the object a
        relocation made room for, ``Decision.blockers`` the relocated objects this one needed.
        The target's ``time_ms`` holds the search time, the others only their own pick.
        ``extras``: ``exact`` (True when proven optimal), ``lower_bound`` (objects the target
        alone needs), ``expansions`` (search nodes).
        Infeasible (``decisions=()``) when the walls close the target's cone, when every way
        out needs an object that can never leave, or when no order of removals frees it.
    """
    start = time.perf_counter()
    layout = layout_for(scene, layout, hand)
    t = layout.target
    target_id = layout.ids[t]

    def infeasible(reason: str, **extras: object) -> Plan:
        return Plan(method=METHOD, hand=layout.hand.kind, target=target_id, decisions=(),
                    feasible=False, reason=reason,
                    planning_time_ms=(time.perf_counter() - start) * 1e3, extras=dict(extras))

    search = _Search(layout, options.max_expansions, options.doom_horizon)
    if search.segments(t).trapped:
        return infeasible(f"the walls close every approach direction of target {target_id!r}",
                          exact=True)
    lower = search.lower_bound()
    if lower is None:
        return infeasible(f"every way out of target {target_id!r} needs an object that can "
                          "never leave (walled in, or blocked by the target)", exact=True)

    best: tuple[list[int], dict[int, int]] | None = None
    exact = True
    try:
        best = search.solve(layout.n - 1)
        # Tighten from above: a failure under a bound is memoised for every smaller one, so
        # only the last, failing run (bound = optimum - 1) searches exhaustively.
        while best is not None and len(best[0]) > lower:
            found = search.solve(len(best[0]) - 1)
            if found is None:
                break
            best = found
    except _BudgetExhausted:
        exact = False
        logger.warning("optimal: search budget (%d expansions, depth %d) exhausted on %s; plan "
                       "is not proven optimal", options.max_expansions, _MAX_DEPTH, scene.name)
    extras = {"exact": exact, "lower_bound": lower, "expansions": search.expansions}
    if best is None:
        if not exact:
            return infeasible(f"search budget ({options.max_expansions} expansions) exhausted "
                              f"before any plan for target {target_id!r} was found", **extras)
        return infeasible(f"no order of removals frees target {target_id!r}: the objects it "
                          "needs gone block each other or need it gone", **extras)

    order, committer = best
    parents = _parents(order, committer, t)
    children: dict[int, list[int]] = {}
    for i in order:
        children.setdefault(parents[i], []).append(i)
    search_ms = (time.perf_counter() - start) * 1e3
    present = layout.all_present()
    decisions = []
    for i in [*order, t]:
        tick = time.perf_counter()
        decision = pick(layout, i, present, blockers=tuple(children.get(i, ())),
                        parent=parents.get(i))
        spent = (time.perf_counter() - tick) * 1e3 + (search_ms if i == t else 0.0)
        decisions.append(replace(decision, time_ms=spent))
    return Plan(method=METHOD, hand=layout.hand.kind, target=target_id, decisions=tuple(decisions),
                planning_time_ms=(time.perf_counter() - start) * 1e3, extras=extras)
