"""Local swap search: replace one contact by another candidate while the quality improves.

Every sweep evaluates all m × (N − m) single swaps of the current set in batches (no Python loop
per candidate; for m = 7 in closed form, planners.evaluate.screen_swaps) and takes the best
(steepest ascent); it stops at a local optimum — no swap improves by more than a relative
1e-9 — or at the deadline. Local optima are escaped by kicks (iterated local search).
"""

from __future__ import annotations

import contextlib

import numpy as np

from .base import Evaluator, Plan, Planner, register
from .evaluate import outside_of, well_posed
from .greedy import greedy_logdet
from .problem import repeated_sites

__all__ = ["swap_search", "iterated_swap_search", "run_restart", "SwapPlanner"]

#: Relative improvement below which a swap does not count (round-off in λ_min is ~1e-15).
MIN_GAIN = 1e-9
FULL_RANK_ONLY = False


def _neighbours(current, n):
    """All single swaps of ``current`` (m,) among n candidates: (m·(n − m), m), sorted rows."""
    m = len(current)
    outside = np.setdiff1d(np.arange(n), current)
    sets = np.repeat(current[None, :], m * len(outside), axis=0)
    pos = np.repeat(np.arange(m), len(outside))
    sets[np.arange(len(sets)), pos] = np.tile(outside, m)
    return np.sort(sets, axis=1)


def swap_search(evaluator: Evaluator, start, label="swap", quality=None):
    """Steepest-ascent swap search from ``start`` (m,). Returns (indices, quality).

    The neighbourhood comes from ``evaluator.swaps`` (closed form for m = 7) and, for m = 7,
    leaves out swaps to sets that do not resist all six motions to first order (see
    planners.evaluate.screen_swaps). The chosen swap's quality is re-screened by the evaluator
    itself, so the result is exactly what planners.evaluate.screen gives for that set."""
    current = np.sort(np.asarray(start))
    q = float(evaluator(current[None])[0]) if quality is None else quality
    evaluator.trace.record(label, q)
    G = evaluator.problem.terms.G
    while not evaluator.out_of_time():
        # a full-rank set without an equilibrium climbs its margin among full-rank sets only:
        # through rank-deficient ones it would reach a feasible set that leaves a motion
        # unresisted (quality 0), where no single swap can restore it in equilibrium
        full = FULL_RANK_ONLY or (q <= 0 and bool(well_posed(G[current][None])[0]))
        sets, qs = evaluator.swaps(current, floor=q, full_rank_only=full)
        j = int(np.argmax(qs))
        if qs[j] <= q + MIN_GAIN * max(abs(q), 1e-300):
            break
        q_new = float(evaluator(sets[j][None])[0])
        if q_new <= q + MIN_GAIN * max(abs(q), 1e-300):
            break                        # the closed form and the screen disagree at round-off
        current, q = sets[j], q_new
        evaluator.trace.record(label, q)
    return current, q


#: Iterated local search after each restart's descent: kick KICK_SIZE contacts to random
#: candidates (a random one of KICK_BATCH such kicks among those keeping KICK_KEEP of the
#: quality), descend again, keep the result if it is better; a restart ends after
#: KICK_PATIENCE kicks in a row that did not improve.
KICK_SIZE = 2
KICK_BATCH = 64
KICK_PATIENCE = 30
KICK_KEEP = 0.5


def distinct_draws(rng, n, k, rows):
    """``rows`` draws of k distinct integers in [0, n), each uniform among the ordered k-tuples
    of distinct values (rows with a repeat are drawn again): (rows, k) int. Needs n >= k."""
    out = rng.integers(n, size=(rows, k))
    while k > 1:
        s = np.sort(out, axis=1)
        again = np.flatnonzero((s[:, 1:] == s[:, :-1]).any(axis=1))
        if len(again) == 0:
            break
        out[again] = rng.integers(n, size=(len(again), k))
    return out


def kick_sets(current, outside, rng, batch=KICK_BATCH, size=KICK_SIZE):
    """``batch`` random kicks of the sorted set ``current`` (m,): in each, ``size`` distinct
    positions get ``size`` distinct candidates of ``outside`` (those not in ``current``), all
    uniform; (batch, m) sorted rows."""
    pos = np.argsort(rng.random((batch, len(current))), axis=1)[:, :size]
    sets = np.repeat(current[None], batch, axis=0)
    np.put_along_axis(sets, pos, outside[distinct_draws(rng, len(outside), size, batch)],
                      axis=1)
    return np.sort(sets, axis=1)


def _kick(evaluator, current, q_current, rng, tries=4):
    """A random perturbation of ``current`` (see KICK_SIZE) that keeps at least KICK_KEEP of its
    quality ``q_current`` (> 0): (sorted set (m,), its score), or None if ``tries`` batches of
    kicks found none. (Descents from infeasible or rank-deficient sets — feasible, with a tiny
    quality from the curvature terms alone — climb through sets only Dykstra can screen.)"""
    outside = outside_of(current, len(evaluator.problem.terms))
    if len(outside) < KICK_SIZE:
        return None
    for _ in range(tries):
        sets = kick_sets(current, outside, rng)
        terms = evaluator.problem.terms
        if terms.site is not None:                   # each site once (docs/theory.md §25)
            sets = sets[~repeated_sites(terms, sets)]
        if not terms.frictional and len(current) > terms.G.shape[1]:
            sets = sets[well_posed(terms.G[sets])]   # full rank only (first-order sets)
        qs = evaluator(sets)
        good = np.flatnonzero(qs >= KICK_KEEP * q_current)
        if len(good):
            j = int(rng.choice(good))
            return sets[j], float(qs[j])
    return None


def iterated_swap_search(evaluator: Evaluator, start, rng, label="swap",
                         patience=KICK_PATIENCE):
    """Swap search from ``start``, then kicks and descents (see KICK_PATIENCE) until
    ``patience`` kicks in a row bring nothing or time runs out (each new best is told to
    ``evaluator.improved``: the last ~30–60 % of a restart is those kicks, in which a parallel
    search refines that best on a free core). Returns (indices, quality)."""
    best, best_q = swap_search(evaluator, start, label=label)
    evaluator.improved(best, best_q)
    fails = 0
    while fails < patience and best_q > 0 and not evaluator.out_of_time():
        kick = _kick(evaluator, best, best_q, rng)
        if kick is None:
            fails += 1
            continue
        idx, q = swap_search(evaluator, kick[0], label=label, quality=kick[1])
        if q > best_q + MIN_GAIN * max(abs(best_q), 1e-300):
            best, best_q, fails = idx, q, 0
            evaluator.improved(best, best_q)
        else:
            fails += 1
    return best, best_q


#: Random sets screened for each restart's start (a few percent of random 7-sets of a part's
#: candidates admit an equilibrium preload; 2048 gives dozens to choose from).
START_BATCH = 2048
#: Randomized greedy log-det sets (each step picks among the START_TOP best gains) added to the
#: start batch. Random sets on prismatic parts often miss a face direction (about half of the
#: random 7-sets on l_bracket leave a translation unresisted) and the few feasible ones can be
#: rank-deficient, with a tiny quality and a neighbourhood that only Dykstra can screen; log det
#: rewards spanning all six directions, so these starts are full rank.
START_GREEDY = 32
START_TOP = 8
#: A restart that begins with less than SHORT_START_SECONDS of search left (a short
#: --time-limit) makes START_GREEDY_SHORT randomized greedy sets instead of START_GREEDY, so
#: that its first descent starts sooner: the 32 took ~0.07–0.13 s of the ~0.15 s start on
#: l_bracket, where none of them admitted an equilibrium (the start was one of the 2048 random
#: sets). Measured there (24 restarts, best of two restarts at each time since their start,
#: relative to a 60 s plan): with 32 greedy sets 0.72, 0.91, 0.955, 0.977 at 0.2, 0.3, 0.4,
#: 0.5 s; with 8, 0.87, 0.956, 0.971, 0.973; with 4, 0.89, 0.936, 0.963, 0.978.
START_GREEDY_SHORT = 8
SHORT_START_SECONDS = 1.0


def greedy_starts(evaluator: Evaluator) -> int:
    """How many randomized greedy sets a restart's start makes: START_GREEDY, or
    START_GREEDY_SHORT when less than SHORT_START_SECONDS are left to the evaluator's deadline."""
    if evaluator.deadline is None:
        return START_GREEDY
    left = evaluator.deadline - evaluator.trace.elapsed()
    return START_GREEDY_SHORT if left < SHORT_START_SECONDS else START_GREEDY


def _start(problem, evaluator, rng, m, greedy, n_greedy=None):
    """The best-scoring of START_BATCH random sets and ``n_greedy`` (default START_GREEDY)
    randomized greedy sets (and the deterministic greedy log-det set if asked)."""
    n = len(problem.terms)
    # m distinct candidates per row, uniform (distinct_draws: 2048 x m draws; an argpartition
    # of 2048 x n uniforms took ~0.06 s of a restart's ~0.09 s start on l_bracket)
    sets = np.sort(distinct_draws(rng, n, m, START_BATCH), axis=1)
    top = min(START_TOP, n - m + 1)
    extra = [np.sort(greedy_logdet(problem.terms, m, rng=rng, top=top))
             for _ in range(START_GREEDY if n_greedy is None else n_greedy)]
    if greedy:
        extra.append(np.sort(greedy_logdet(problem.terms, m)))
    sets = np.vstack([np.array(extra), sets])
    full = well_posed(problem.terms.G[sets])
    if np.any(full):
        sets = sets[full]
    qs = evaluator(sets)
    # start from a set that resists all six motions to first order (the search stays among
    # those): a rank-deficient set can be feasible with a tiny quality (curvature alone holds
    # it), and one swap cannot leave it (restoring the missing direction in equilibrium takes
    # two new contacts at once); an infeasible full-rank start climbs its margin instead
    return sets[int(np.argmax(qs))]


#: Fresh starts a restart may take when its search ends without any set that admits an
#: equilibrium preload and a positive quality (few candidate sets restrain every motion on
#: some parts: a shaft's rotation about its axis needs contacts on its flat).
INFEASIBLE_RETRIES = 3


def run_restart(problem, evaluator: Evaluator, r: int, rng, least: bool | None = None):
    """Restart ``r`` of the multistart: a start (restart 0 also considers the deterministic
    greedy log-det set), the iterated swap search, and up to INFEASIBLE_RETRIES fresh starts if
    it found no set with an equilibrium preload. Depends on (problem, r, rng) only (and on the
    evaluator's deadline: with less than SHORT_START_SECONDS left its start makes fewer greedy
    sets, :func:`greedy_starts`): restarts can run in any order or process. Returns (indices,
    quality).

    The least a search does, whatever its deadline (a time limit that the stages before the
    search used up, on a busy machine): restart 0's first descent runs to its local optimum
    (~0.05–0.2 s; on l_bracket it takes the start from ~0.2 to ~0.9 of a 60 s plan), and if the
    deadline then leaves it without a set that holds the part, it gets up to INFEASIBLE_RETRIES
    more descents from fresh starts past the deadline (:func:`_past_the_deadline`): a plan
    past the limit (the command warns it ran over) rather than none. ``least``: whether this
    restart's first descent runs to its optimum so (default: restart 0's only;
    planners.parallel gives it to the restarts that start beside restart 0, one per worker,
    which end at about the same time)."""
    m = problem.settings.contacts
    start = _start(problem, evaluator, rng, m, greedy=(r == 0),
                   n_greedy=greedy_starts(evaluator))
    label = f"restart {r}"
    if (r == 0 if least is None else least) and evaluator.deadline is not None:
        with _past_the_deadline(evaluator):
            start, _ = swap_search(evaluator, start, label=label)
    idx, q = iterated_swap_search(evaluator, start, rng, label=label)
    for _ in range(INFEASIBLE_RETRIES):   # a restart that found no set holding the part
        if q > 0 or evaluator.out_of_time():  # (no equilibrium, or 0 Hz) gets fresh starts
            break
        start = _start(problem, evaluator, rng, m, greedy=False,
                       n_greedy=greedy_starts(evaluator))
        idx, q = iterated_swap_search(evaluator, start, rng, label=label)
    if q <= 0 and r == 0 and evaluator.deadline is not None and evaluator.out_of_time():
        # (l_bracket: one random 7-set in ~2000 admits an equilibrium)
        # fresh descents while the grace lasts (each start ~0.02 s, a descent ~0.1 s on
        # l_bracket): on parts where few sets hold (a shaft's flat), a fixed few missed
        with _past_the_deadline(evaluator):
            while q <= 0 and not evaluator.out_of_time():
                start = _start(problem, evaluator, rng, m, greedy=False,
                               n_greedy=START_GREEDY_SHORT)
                idx, q = iterated_swap_search(evaluator, start, rng, label=label, patience=0)
    return idx, q


@contextlib.contextmanager
def _past_the_deadline(evaluator: Evaluator):
    """A block in which ``evaluator``'s deadline is extended by PAST_DEADLINE_GRACE of itself
    (at least PAST_DEADLINE_MIN s past now; restored after it): a descent that takes ~0.1 s
    frictionless runs to its end, one whose sweeps take seconds (friction's cone screening, a
    7-set sweep ~1.5 s) stops there instead of running minutes past the limit."""
    deadline = evaluator.deadline
    if deadline is not None:
        evaluator.deadline = max(deadline, evaluator.trace.elapsed()
                                 + max(PAST_DEADLINE_GRACE * deadline, PAST_DEADLINE_MIN))
    try:
        yield evaluator
    finally:
        evaluator.deadline = deadline


#: See :func:`_past_the_deadline`.
PAST_DEADLINE_GRACE = 0.25
PAST_DEADLINE_MIN = 0.5


@register
class SwapPlanner(Planner):
    """Multistart iterated swap search: each restart starts from the best of a seeded batch of
    random and randomized greedy sets (restart 0 also considers the greedy log-det set),
    descends by swaps, then perturbs and re-descends (iterated local search); the best restart
    wins (the first of equal ones) and the spread of the restarts is reported.

    Restart r draws from its own stream (planners.parallel.restart_seeds), so the restarts and
    the best plan are the same whether they run here one after the other or in parallel
    processes (planners.parallel.run_restarts, ``--jobs``)."""

    name = "swap"
    run_restart = staticmethod(run_restart)

    def plan(self, problem, evaluator: Evaluator, rng) -> Plan:
        from .parallel import run_restarts

        return run_restarts(self, problem, evaluator, rng, jobs=1)
