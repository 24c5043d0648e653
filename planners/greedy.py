"""Greedy start: add contacts one at a time maximizing log det of the first-order stiffness.

With every candidate at its stress-limited force, contact j adds k_j g̃_j g̃_jᵀ to the whitened
first-order stiffness (k_j = f'_j at f_max,j). By the matrix determinant lemma the gain in
log det(A + k g̃ g̃ᵀ) is log(1 + k_j g̃_jᵀ A⁻¹ g̃_j): one batched evaluation over all candidates
per step. log det rewards spreading stiffness over all six directions, a good start for the
λ_min search. ``randomized`` picks among the top few by gain (for multistart).
"""

from __future__ import annotations

import numpy as np

from .base import Evaluator, Plan, Planner, register

__all__ = ["greedy_logdet", "GreedyPlanner"]


def greedy_logdet(terms, m, rng=None, top=1, start=()):
    """Indices (m,) chosen greedily (see the module docstring).

    terms : ContactSet; m : contacts; rng, top : pick uniformly among the ``top`` best gains
    (top = 1: deterministic); start : indices already chosen. A chosen row's site (its surface
    point, with any other tip radius: ``terms.site``) is not offered again.
    """
    if terms.frictional:
        return _greedy_friction(terms, m, rng, top, start)
    k = terms.fprime(slice(None), terms.f_max)
    g = terms.Gw
    scale = np.trace(np.einsum("i,ij,ik->jk", k, g, g)) / (6 * len(k))
    A = 1e-6 * scale * np.eye(6)            # regularizer: log det of a rank-deficient sum
    chosen = list(start)
    for i in chosen:
        A += k[i] * np.outer(g[i], g[i])
    while len(chosen) < m:
        Ai = np.linalg.inv(A)
        gain = np.log1p(k * np.einsum("ij,jk,ik->i", g, Ai, g))
        gain[chosen] = -np.inf
        _block_sites(terms, chosen, gain)
        j = _pick(gain, rng, top)
        chosen.append(j)
        A += k[j] * np.outer(g[j], g[j])
    return np.array(chosen)


def _block_sites(terms, chosen, gain) -> None:
    """Set ``gain`` (n,) to −inf at every row on the site of a ``chosen`` one (docs/theory.md
    §25: a set uses a surface point once, with one tip radius); nothing without sites."""
    if terms.site is not None and len(chosen):
        gain[np.isin(terms.site, terms.site[np.asarray(chosen)])] = -np.inf


def _greedy_friction(terms, m, rng=None, top=1, start=()):
    """:func:`greedy_logdet` with the no-slip tangential springs at f_max in the first-order
    stiffness too: each candidate adds the rank-3 V_j V_jᵀ, V_j = [√f'_j g̃_j, √k_j1 g̃_j1,
    √k_j2 g̃_j2], and the gain is log det(I₃ + V_jᵀ A⁻¹ V_j) (the matrix determinant lemma)."""
    k = terms.fprime(slice(None), terms.f_max)
    kt = terms.kt_coef * np.cbrt(terms.f_max)[:, None]
    V = np.concatenate([terms.Gw[:, None, :] * np.sqrt(k)[:, None, None],
                        terms.Gtw * np.sqrt(kt)[..., None]], axis=1)     # (n, 3, 6)
    A = 1e-6 * np.einsum("iaj,iaj->", V, V) / (6 * len(k)) * np.eye(6)
    chosen = list(start)
    for i in chosen:
        A += V[i].T @ V[i]
    eye = np.eye(V.shape[1])
    while len(chosen) < m:
        Ai = np.linalg.inv(A)
        gain = np.linalg.slogdet(eye + np.einsum("iaj,jk,ibk->iab", V, Ai, V))[1]
        gain[chosen] = -np.inf
        _block_sites(terms, chosen, gain)
        j = _pick(gain, rng, top)
        chosen.append(j)
        A += V[j].T @ V[j]
    return np.array(chosen)


def _pick(gain, rng, top) -> int:
    """The candidate of largest gain, or (``top`` > 1 with ``rng``) one drawn uniformly among
    the ``top`` largest finite gains."""
    if top > 1 and rng is not None:
        best = np.argsort(gain)[::-1][:top]
        best = best[np.isfinite(gain[best])]
        return int(rng.choice(best))
    return int(np.argmax(gain))


@register
class GreedyPlanner(Planner):
    """Greedy log-det sets alone (a baseline and the first stage of the others): the
    deterministic one and, until the deadline or GREEDY_SETS sets, randomized ones (pick among
    the top 8 gains); the best set with an equilibrium preload wins. log det ignores
    equilibrium, so the deterministic set alone often admits no preload with every contact
    loaded."""

    name = "greedy"

    def plan(self, problem, evaluator: Evaluator, rng) -> Plan:
        m = problem.settings.contacts
        best = np.sort(greedy_logdet(problem.terms, m))
        best_q = float(evaluator(best[None])[0])
        evaluator.trace.record(self.name, best_q)
        for _ in range(GREEDY_SETS):
            if evaluator.out_of_time():
                break
            idx = np.sort(greedy_logdet(problem.terms, m, rng=rng, top=8))
            q = float(evaluator(idx[None])[0])
            if q > best_q:
                best, best_q = idx, q
                evaluator.trace.record(self.name, q)
        return Plan(best, best_q, self.name, evaluator.trace, [best_q],
                    evaluator.trace.evaluations, evaluator.trace.elapsed())


#: Randomized greedy sets the greedy planner tries after the deterministic one.
GREEDY_SETS = 256
