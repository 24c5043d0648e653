"""Local swap search: replace one contact by another candidate while the quality improves.

Every sweep evaluates all m × (N − m) single swaps of the current set in batches (no Python loop
per candidate) and takes the best (steepest ascent); it stops at a local optimum — no swap
improves by more than a relative 1e-9 — or at the deadline.
"""

from __future__ import annotations

import numpy as np

from .base import Evaluator, Plan, Planner, register
from .greedy import greedy_logdet

__all__ = ["swap_search", "SwapPlanner"]

#: Relative improvement below which a swap does not count (round-off in λ_min is ~1e-15).
MIN_GAIN = 1e-9


def _neighbours(current, n):
    """All single swaps of ``current`` (m,) among n candidates: (m·(n − m), m), sorted rows."""
    m = len(current)
    outside = np.setdiff1d(np.arange(n), current)
    sets = np.repeat(current[None, :], m * len(outside), axis=0)
    pos = np.repeat(np.arange(m), len(outside))
    sets[np.arange(len(sets)), pos] = np.tile(outside, m)
    return np.sort(sets, axis=1)


def swap_search(evaluator: Evaluator, start, label="swap", quality=None):
    """Steepest-ascent swap search from ``start`` (m,). Returns (indices, quality)."""
    n = len(evaluator.problem.terms)
    current = np.sort(np.asarray(start))
    q = float(evaluator(current[None])[0]) if quality is None else quality
    evaluator.trace.record(label, q)
    while not evaluator.out_of_time():
        sets = _neighbours(current, n)
        qs = evaluator(sets)
        j = int(np.argmax(qs))
        if qs[j] <= q + MIN_GAIN * max(abs(q), 1e-300):
            break
        current, q = sets[j], float(qs[j])
        evaluator.trace.record(label, q)
    return current, q


#: Random sets screened for each restart's start (a few percent of random 7-sets of a part's
#: candidates admit an equilibrium preload; 2048 gives dozens to choose from).
START_BATCH = 2048


def _start(problem, evaluator, rng, m, greedy):
    """The best-scoring of START_BATCH random sets (and the greedy log-det set if asked)."""
    n = len(problem.terms)
    sets = np.sort(np.argpartition(rng.random((START_BATCH, n)), m, axis=1)[:, :m], axis=1)
    if greedy:
        sets = np.vstack([np.sort(greedy_logdet(problem.terms, m))[None], sets])
    qs = evaluator(sets)
    return sets[int(np.argmax(qs))]


@register
class SwapPlanner(Planner):
    """Multistart swap search: each restart starts from the best of a seeded random batch of sets
    (restart 0 also considers the greedy log-det set); the best restart wins and the spread of
    the restarts is reported."""

    name = "swap"

    def plan(self, problem, evaluator: Evaluator, rng) -> Plan:
        m = problem.settings.contacts
        best, best_q, results = None, -np.inf, []
        restarts = max(1, problem.settings.restarts)
        for r in range(restarts):
            if r > 0 and evaluator.out_of_time():
                break
            start = _start(problem, evaluator, rng, m, greedy=(r == 0))
            idx, q = swap_search(evaluator, start, label=f"restart {r}")
            results.append(q)
            if q > best_q:
                best, best_q = idx, q
        return Plan(best, best_q, self.name, evaluator.trace, results,
                    evaluator.trace.evaluations, evaluator.trace.elapsed())
