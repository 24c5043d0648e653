"""Baselines: random search with the same time budget, and exhaustive search on small sets."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np

from hertzfix.errors import PlanningError

from .base import Evaluator, Plan, Planner, register

__all__ = ["RandomPlanner", "ExhaustivePlanner", "EXHAUSTIVE_LIMIT"]

#: Largest number of sets exhaustive search will evaluate (about a minute on this machine).
EXHAUSTIVE_LIMIT = 3_000_000


@register
class RandomPlanner(Planner):
    """Uniformly random m-subsets of the candidates, in batches, until the budget is spent (one
    batch without a budget); never more sets than ``max_evaluations``."""

    name = "random"
    batch = 2048

    def plan(self, problem, evaluator: Evaluator, rng) -> Plan:
        n, m = len(problem.terms), problem.settings.contacts
        best, best_q = None, -np.inf
        while True:
            keys = rng.random((self.batch, n))
            sets = np.sort(np.argpartition(keys, m, axis=1)[:, :m], axis=1)
            left = evaluator.evaluations_left()
            if left is not None:
                sets = sets[:left]
            if len(sets) == 0:
                break
            qs = evaluator(sets)
            j = int(np.argmax(qs))
            if qs[j] > best_q:
                best, best_q = sets[j], float(qs[j])
            evaluator.trace.record(self.name, best_q)
            if evaluator.out_of_time() or not evaluator.bounded():
                break
        return Plan(best, best_q, self.name, evaluator.trace, [best_q],
                    evaluator.trace.evaluations, evaluator.trace.elapsed())


@register
class ExhaustivePlanner(Planner):
    """Every m-subset of the candidates (refused above EXHAUSTIVE_LIMIT sets)."""

    name = "exhaustive"
    batch = 8192

    def plan(self, problem, evaluator: Evaluator, rng) -> Plan:
        n, m = len(problem.terms), problem.settings.contacts
        total = math.comb(n, m)
        if total > EXHAUSTIVE_LIMIT:
            raise PlanningError(f"exhaustive search over C({n}, {m}) = {total:.3g} sets exceeds "
                                f"{EXHAUSTIVE_LIMIT:.0e}; use fewer candidates or another planner")
        best, best_q = None, -np.inf
        it = combinations(range(n), m)
        while True:
            block = np.array([c for _, c in zip(range(self.batch), it, strict=False)])
            if len(block) == 0:
                break
            qs = evaluator(block)
            j = int(np.argmax(qs))
            if qs[j] > best_q:
                best, best_q = block[j], float(qs[j])
                evaluator.trace.record(self.name, best_q)
        return Plan(best, best_q, self.name, evaluator.trace, [best_q],
                    evaluator.trace.evaluations, evaluator.trace.elapsed())
