"""The Planner interface, the Plan it returns, and the shared search bookkeeping.

A planner takes a :class:`~hertzfix.planners.problem.Problem` (part, tip, number of contacts,
objective, constraints, seed, time budget) and returns a :class:`Plan`. Planners register by
name in :data:`PLANNERS`; ``hertzfix plan --planner NAME`` picks one.
"""

from __future__ import annotations

import abc
import time
from dataclasses import dataclass, field

import numpy as np

from hertzfix.errors import PlanningError

from .evaluate import INFEASIBLE, screen, screen_swaps

__all__ = ["Plan", "Trace", "Planner", "PLANNERS", "register", "get_planner", "Evaluator"]


class Trace:
    """Best quality found so far against wall time, per search label (for convergence.png)."""

    def __init__(self, t0: float | None = None):
        self.t0 = time.perf_counter() if t0 is None else t0   # a time.perf_counter() value
        self.events: list[tuple[float, str, float]] = []
        self.evaluations = 0

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def record(self, label: str, quality: float):
        """Note a best-so-far value (scores of infeasible sets are not recorded)."""
        if quality > INFEASIBLE:
            self.events.append((self.elapsed(), label, float(quality)))

    def curves(self) -> dict:
        """label -> (times (k,), best-so-far (k,)); plus "overall" across labels."""
        out, best = {}, {}
        overall_t, overall_q, top = [], [], -np.inf
        for t, label, q in self.events:
            b = max(best.get(label, -np.inf), q)
            best[label] = b
            ts, qs = out.setdefault(label, ([], []))
            ts.append(t)
            qs.append(b)
            if q > top:
                top = q
                overall_t.append(t)
                overall_q.append(q)
        curves = {k: (np.array(v[0]), np.array(v[1])) for k, v in out.items()}
        if len(curves) > 1:
            curves["overall"] = (np.array(overall_t), np.array(overall_q))
        return curves

    def to_list(self):
        return [{"t": t, "label": label, "quality": q if np.isfinite(q) else None}
                for t, label, q in self.events]


#: Sets per screened chunk when screening is slow (friction, ε): the deadline is checked
#: between chunks.
SLOW_CHUNK = 512
#: Held sets per screened batch whose ε the ε objective computes by a hull (the stiffest by
#: λ_min): a hull costs ~1 ms, a batch of swaps holds thousands of sets (frictionless sets of 7
#: take the closed form :func:`simplex_epsilon`, all of them).
EPSILON_TOP = 128


def set_epsilon(problem, idx) -> np.ndarray:
    """The Ferrari–Canny ε (docs/theory.md §20, N per N of total normal force) of contact sets idx
    (B, m) of a problem's candidates: cones of 8 edges from the first tangent of each contact
    (frictionless: the normals alone), torques about the centre of mass over the problem's ℓ;
    the search's value for ``--objective epsilon`` (soft-finger spin limits, which depend on the
    preload, only in the finished plan's ε). Zero without force closure."""
    from hertzfix.mechanics.epsilon import epsilon

    t = problem.terms
    idx = np.asarray(idx)
    if not t.frictional and idx.ndim == 2 and idx.shape[1] == 7:
        return simplex_epsilon(t.points[idx], t.normals[idx], problem.origin, problem.length)
    out = np.zeros(len(idx))
    for b, rows in enumerate(idx):
        mu = t.mu[rows] if t.frictional else np.zeros(len(rows))
        tangent = t.tangents[rows, 0] if t.frictional else None
        out[b] = epsilon(t.points[rows], t.normals[rows], mu, problem.origin, problem.length,
                         tangent=tangent).eps
    return out


def simplex_epsilon(points, normals, origin, length) -> np.ndarray:
    """ε of frictionless sets of d + 1 = 7 contacts in closed form (docs/theory.md Eq. 23.6),
    batched: their 7 primitive wrenches w_i = (n_i, r_i × n_i / ℓ) are the vertices of a simplex
    in R⁶; with the barycentric coordinates β(x) = M⁻¹ [x; 1], M = [Wᵀ; 1ᵀ] (7 x 7), facet i is
    {β_i = 0} and its distance from the origin is β_i(0) / ‖(M⁻¹)_{i,:6}‖, so

        ε = min_i λ_i / ‖(M⁻¹)_{i,:6}‖,   λ = β(0) = M⁻¹ e₇,

    positive exactly when every λ_i > 0 (the origin inside: force closure), else 0.

    points, normals (B, 7, 3) m and unit (into the part); origin (3,) m; length ℓ m.
    Returns (B,) N per N of total normal force."""
    n = np.asarray(normals, dtype=float)
    r = np.asarray(points, dtype=float) - np.asarray(origin, dtype=float)
    W = np.concatenate([n, np.cross(r, n) / float(length)], axis=-1)      # (B, 7, 6)
    M = np.concatenate([np.swapaxes(W, 1, 2), np.ones(W.shape[:2])[:, None, :]], axis=1)
    out = np.zeros(len(W))
    ok = np.abs(np.linalg.det(M)) > 1e-12 * np.prod(np.linalg.norm(M, axis=1), axis=-1)
    if np.any(ok):
        Mi = np.linalg.inv(M[ok])
        lam = Mi[:, :, 6]
        eps = np.min(lam / np.linalg.norm(Mi[:, :, :6], axis=-1), axis=-1)
        out[ok] = np.where(np.all(lam > 0, axis=-1), eps, 0.0)
    return out


class Evaluator:
    """Screens contact sets of a problem, counts evaluations and keeps the trace.

    The search budget is a ``deadline`` (s since ``trace.t0``) and/or ``max_evaluations`` (sets
    screened): planners stop when :meth:`out_of_time` says either is spent. A budget in
    evaluations makes a comparison of planners independent of the machine's load.
    """

    def __init__(self, problem, trace: Trace | None = None, deadline: float | None = None,
                 counter=None, max_evaluations: int | None = None, on_improved=None,
                 stop=None):
        self.problem = problem
        self.trace = trace or Trace()
        self.deadline = deadline           # seconds since trace.t0
        self.counter = counter             # a shared multiprocessing.Value summing evaluations
        self.max_evaluations = max_evaluations
        self.on_improved = on_improved     # on_improved(indices, quality): see improved()
        self.stop = stop                   # stop() -> bool: the caller called the search off

    def improved(self, indices, quality: float) -> None:
        """A planner's note that ``indices`` (m,) is its best set so far, of search quality
        ``quality``: passed to ``on_improved`` (a parallel search's worker publishes it, so that
        the main process can refine it on a free core before the restart ends:
        planners.parallel)."""
        if self.on_improved is not None:
            self.on_improved(indices, quality)

    def _count(self, k: int):
        self.trace.evaluations += k
        if self.counter is not None:
            with self.counter.get_lock():
                self.counter.value += k

    def __call__(self, idx, chunk=4096):
        """Search scores of sets idx (B, m): the quality where an equilibrium preload exists,
        INFEASIBLE + margin elsewhere (see planners.evaluate)."""
        idx = np.atleast_2d(np.asarray(idx))
        s = self.problem.settings
        q = np.empty(len(idx))
        if self.problem.terms.frictional or s.objective == "epsilon":
            chunk = min(chunk, SLOW_CHUNK)
        for a in range(0, len(idx), chunk):
            if a and self.out_of_time():
                # a slow batch (friction's cone screening, ε's hulls: seconds per sweep) stops
                # at the deadline; the sets not screened score below every screened one
                q[a:] = INFEASIBLE - 2.0
                idx = idx[:a]
                break
            r = screen(self.problem.terms, idx[a:a + chunk], s.min_force_fraction, s.total_force,
                       self.problem.quality)
            q[a:a + chunk] = r.score
            if s.objective == "epsilon":
                # ε (a convex hull per set) only for the EPSILON_TOP stiffest held sets of the
                # batch; the other held sets score 0, below any set in force closure
                held = np.flatnonzero(r.feasible & (r.lam > 0))
                t = self.problem.terms
                if len(held) > EPSILON_TOP and (t.frictional or idx.shape[1] != 7):
                    top = held[np.argsort(r.lam[held])[::-1][:EPSILON_TOP]]
                    q[a + held] = 0.0
                    held = np.sort(top)
                q[a + held] = set_epsilon(self.problem, idx[a + held])
        self._count(len(idx))
        return q

    def swaps(self, current, floor=None, full_rank_only=False):
        """All single swaps of ``current`` (m,) and their scores: (sets (S, m), scores (S,)).
        For m = 7 frictionless by the closed form of planners.evaluate.screen_swaps, else by
        screening the stacked sets. ``floor`` (a quality): swaps that cannot beat it may be
        scored by an upper bound below it instead of their exact quality; ``full_rank_only``:
        swaps that leave a motion unresisted to first order score −inf (m = 7 only)."""
        current = np.sort(np.asarray(current))
        s = self.problem.settings
        terms = self.problem.terms
        m = len(current)
        if m == terms.G.shape[1] + 1 and not terms.frictional and s.objective != "epsilon":
            lam_floor = None
            if floor is not None and floor > INFEASIBLE:
                lam_floor = float(self.problem.lambda_of_quality(floor))
            sets, q = screen_swaps(terms, current, s.min_force_fraction, s.total_force,
                                   self.problem.quality, floor=lam_floor,
                                   full_rank_only=full_rank_only)
            self._count(len(sets))
            return sets, q
        n = len(terms)
        outside = np.setdiff1d(np.arange(n), current)
        sets = np.repeat(current[None, :], m * len(outside), axis=0)
        pos = np.repeat(np.arange(m), len(outside))
        sets[np.arange(len(sets)), pos] = np.tile(outside, m)
        sets = np.sort(sets, axis=1)
        return sets, self(sets)

    def out_of_time(self) -> bool:
        """Whether the budget is spent: the deadline has passed or ``max_evaluations`` sets have
        been screened (or the caller's ``stop()`` says the search is called off)."""
        if self.stop is not None and self.stop():
            return True
        if self.max_evaluations is not None and self.trace.evaluations >= self.max_evaluations:
            return True
        return self.deadline is not None and self.trace.elapsed() >= self.deadline

    def evaluations_left(self) -> int | None:
        """Sets that may still be screened under ``max_evaluations`` (None: no such limit)."""
        if self.max_evaluations is None:
            return None
        return max(self.max_evaluations - self.trace.evaluations, 0)

    def bounded(self) -> bool:
        """Whether a budget (deadline or evaluations) is set, so a planner may run until it."""
        return self.deadline is not None or self.max_evaluations is not None


@dataclass
class Plan:
    """The outcome of a search over candidate indices (before the final preload program).

    indices (m,) into problem.candidates; quality (screening model); restarts: the best quality
    of every restart (for the spread); trace; planner name; evaluations; seconds.
    """

    indices: np.ndarray
    quality: float
    planner: str
    trace: Trace
    restarts: list = field(default_factory=list)
    evaluations: int = 0
    seconds: float = 0.0
    refined: object = None        # ContactSet of refined (moved) contacts, if refinement ran


class Planner(abc.ABC):
    """Interface: ``plan(problem, evaluator, rng) -> Plan``."""

    name = "planner"

    @abc.abstractmethod
    def plan(self, problem, evaluator: Evaluator, rng: np.random.Generator) -> Plan:
        """Search the problem's candidates within the evaluator's deadline."""


PLANNERS: dict[str, type[Planner]] = {}


def register(cls):
    PLANNERS[cls.name] = cls
    return cls


def get_planner(name: str) -> Planner:
    if name not in PLANNERS:
        raise PlanningError(f"unknown planner {name!r}; known: {', '.join(sorted(PLANNERS))}")
    return PLANNERS[name]()
