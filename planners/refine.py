"""Continuous refinement of chosen contacts on the surface (a batched compass search).

The discrete search picks m of N sampled points; refinement then moves each contact within its
tangent plane by (u, v), projects it back onto the mesh (closest point), evaluates the part's
recognized surface there (``part.geometry.evaluate``: exact normal and curvatures on analytic
regions) and re-evaluates the screened quality. Moves that leave the contact's region, land
where its surface is unknown (a freeform fit that misses the facet, docs/theory.md Eq. 12.8),
come nearer than the edge margin to a sharp edge, let the contact ellipse reach a region boundary or
lose equilibrium are rejected, and so is a move that takes a contact where the tip fails
``reach.reachable`` — the verification's clearance test (``reach.tip_check``: the tip clears the
part, touches it and comes in free; docs/theory.md §24), at the moved point itself.

The quality is a λ_min, not smooth where eigenvalues cross, so the search uses no gradients: a
compass (coordinate pattern) search within box bounds of one candidate spacing. Each poll
evaluates all 4m moves of the current step at once (:class:`SurfaceMoves`: closest points,
surface geometry, Hertz terms and screening for 4m sets in one batch, ~0.45 ms a set on
l_bracket against ~3.6 ms for one set at a time), takes the best one that improves the quality
by more than MIN_GAIN (relative) and keeps its contacts reachable, and halves the step when
none does. SciPy's derivative-free methods (Powell, Nelder–Mead) evaluate one point at a time,
which is why this search is written here; it replaced Powell's method, which it matched or beat
on every example and real part tried (`benchmarks`' parts, 14 CAD exports), in about half the
time.
"""

from __future__ import annotations

import numpy as np

from hertzfix.errors import ConformingContact
from hertzfix.geometry.mesh.distance import closest_points
from hertzfix.geometry.part import keep_out_box, keep_out_normal
from hertzfix.geometry.reach import reachable

from .evaluate import INFEASIBLE, screen
from .problem import apply_model, candidate_terms, edge_violation, hertzian

__all__ = ["refine_contacts", "SurfaceMoves", "MAX_EVALUATIONS", "FIRST_STEP", "LAST_STEP",
           "MIN_GAIN"]

#: Contact sets a refinement may evaluate (polls of 4m sets each).
MAX_EVALUATIONS = 2000
#: The compass search's first and last step, in candidate spacings (the bounds are ±1).
FIRST_STEP = 0.5
LAST_STEP = 1e-3
#: Relative gain a move must bring to be taken (the screened quality is re-solved exactly
#: afterwards; smaller gains are not worth polls).
MIN_GAIN = 1e-6


class SurfaceMoves:
    """The contacts ``indices`` (m,) of a problem's candidates, moved on the surface.

    ``moves(X)`` for X (B, 2m) — contact i moved by (X[b, 2i], X[b, 2i + 1]) candidate
    spacings along its principal directions (d1, n × d1) and projected back onto the mesh —
    returns (scores (B,), made (B,) list): the screened score of each moved set (planners.
    evaluate.screen; −inf where a contact left its region, lost its Hertz contact, or came too
    near an edge), and for accepted sets (terms, cands, rows): the ContactSet and Candidates of
    the batch and the set's rows in them (:meth:`contacts` takes them out)."""

    def __init__(self, problem, indices):
        self.problem = problem
        self.cand = problem.candidates.select(np.asarray(indices))
        self.m = len(self.cand)
        # [issue 30] each contact keeps its tip radius (m) as it moves (docs/theory.md §25)
        self.tip = (np.full(self.m, float(problem.settings.tip_radius))
                    if problem.terms.tip is None else problem.terms.tip[np.asarray(indices)])
        self.spacing = float(np.sqrt(problem.part.mesh.area / max(len(problem.candidates), 1)))
        self.t1 = self.cand.d1
        self.t2 = np.cross(-self.cand.normals, self.t1)

    def __call__(self, X):
        X = np.asarray(X, dtype=float)
        p, s, m = self.problem, self.problem.settings, self.m
        B = len(X)
        uv = X.reshape(B, m, 2) * self.spacing
        target = self.cand.points + uv[..., :1] * self.t1 + uv[..., 1:] * self.t2  # (B, m, 3)
        points, _, faces = closest_points(p.part.mesh, target.reshape(-1, 3))
        regions = np.tile(self.cand.region, B)
        score = np.full(B, -np.inf)
        made: list = [None] * B
        rows = np.flatnonzero((p.geometry.face_region[faces] == regions).reshape(B, m)
                              .all(axis=1))
        if len(rows) == 0:
            return score, made
        pick = (rows[:, None] * m + np.arange(m)).reshape(-1)
        try:
            known = getattr(p.geometry, "evaluate_known", None)
            if known is not None:       # no move onto a facet whose surface is unknown
                cands, unknown = known(points[pick], regions[pick], project=False,
                                       face=faces[pick])
            else:
                cands = p.geometry.evaluate(points[pick], regions[pick], project=False,
                                            face=faces[pick])
                unknown = np.zeros(len(pick), dtype=bool)
            tip = np.tile(self.tip, len(rows))
            held = (hertzian(cands, tip) & ~unknown).reshape(-1, m).all(axis=1)
            cands = cands.select(np.repeat(held, m))
            rows = rows[held]
            if len(rows) == 0:
                return score, made
            terms = apply_model(candidate_terms(
                cands.points, cands.normals, np.stack([cands.k1, cands.k2], axis=1),
                np.stack([cands.d1, cands.d2], axis=1), np.tile(self.tip, len(rows)), p.E_star,
                p.p_allow, p.origin, p.L_inv), s.model)
        except ConformingContact:     # within the core's tolerance of conforming: one by one
            if B > 1:
                for b in rows:
                    one, its = self(X[b:b + 1])
                    score[b], made[b] = one[0], its[0]
            return score, made
        sets = np.arange(len(rows) * m).reshape(-1, m)
        bad = edge_violation(cands, terms.a_max, s.edge_margin)
        # the user's keep-outs hold for the refined contacts as for the candidates
        for lo, hi in s.keep_out_boxes:
            bad = bad | keep_out_box(cands, lo, hi)
        for direction, angle in s.keep_out_normals:
            bad = bad | keep_out_normal(cands, direction, angle)
        clear = ~bad.reshape(-1, m).any(axis=1)
        if not clear.any():
            return score, made
        scores = screen(terms, sets[clear], s.min_force_fraction, s.total_force,
                        p.quality).score
        for j, r in enumerate(np.flatnonzero(clear)):
            score[rows[r]] = scores[j]
            made[rows[r]] = (terms, cands, sets[r])
        return score, made

    @staticmethod
    def contacts(made):
        """(ContactSet, Candidates) of one accepted set from its entry of ``made``."""
        terms, cands, rows = made
        return terms.take(rows), cands.select(rows)


def refine_contacts(problem, indices, evaluator, max_evaluations=MAX_EVALUATIONS, report=None):
    """Refine the contacts ``indices`` (m,) of the problem's candidates on the surface (the
    compass search of the module docstring), within the evaluator's deadline and
    ``max_evaluations`` sets.

    Returns (ContactSet of the refined contacts or None if nothing improved, quality). The
    move of each contact is bounded by the candidates' mean spacing. ``report`` (a dict, if
    given) receives the final moves "x" (2m,), the "step" at which the search ended (no move of
    twice it improved, unless "evaluations" reached the cap or time ran out) and "evaluations".
    """
    s = problem.settings
    base = problem.terms.take(indices)
    q0 = float(screen(base, np.arange(len(base))[None], s.min_force_fraction, s.total_force,
                      problem.quality).score[0])
    x = np.zeros(2 * len(base))
    step, evaluations, found, q = FIRST_STEP, 0, None, q0
    if q0 > INFEASIBLE:
        moves = SurfaceMoves(problem, indices)
        m = moves.m
        compass = np.vstack([np.eye(2 * m), -np.eye(2 * m)])
        while step >= LAST_STEP and evaluations < max_evaluations and not evaluator.out_of_time():
            trial = np.clip(x + step * compass, -1.0, 1.0)
            trial = trial[np.any(trial != x, axis=1)][:max_evaluations - evaluations]
            if len(trial) == 0:                     # every move clipped to nothing
                step *= 0.5
                continue
            scores, made = moves(trial)
            evaluations += len(trial)
            taken = None
            for j in np.argsort(-scores, kind="stable"):
                if not scores[j] > q + MIN_GAIN * max(abs(q), 1e-300):
                    break
                # the contacts this move displaced must pass the verification's tip test
                # where they now are (the others did)
                terms, cands, rows = made[j]
                moved = rows[np.any(trial[j].reshape(m, 2) != x.reshape(m, 2), axis=1)]
                if np.all(reachable(problem.part, cands.select(moved), moves.tip[moved % m],
                                    problem.approach_length)):
                    taken = j
                    break
            if taken is None:
                step *= 0.5
                continue
            x, q, found = trial[taken], float(scores[taken]), made[taken]
            evaluator.trace.record("refine", q)
    evaluator.trace.evaluations += evaluations
    if report is not None:
        report.update(x=x, step=step, evaluations=evaluations)
    if found is None:
        return None, q0
    terms, cands = SurfaceMoves.contacts(found)
    if not np.all(reachable(problem.part, cands, terms.tip, problem.approach_length)):
        return None, q0                             # a guard: every move kept them reachable
    return terms, q
