"""The load events on the loading path: the multipliers at which a contact lifts off
(or the part escapes), at which a contact reaches its stress limit (docs/theory.md §11), and
with friction at which the first contact is in full slip and the part slides (§19).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from hertzfix.mechanics.loads.equilibrium import Solution
from hertzfix.mechanics.loads.overlap import overlaps
from hertzfix.tol import tol

__all__ = [
    "PathRecord",
    "find_multiplier",
    "MULTIPLIER_MAX",
]


#: Multipliers are searched on (0, MULTIPLIER_MAX]: beyond a thousand times the load the
#: question "at what load does it lift off" has no engineering meaning (the issue's 1e3).
MULTIPLIER_MAX = 1e3


#: The path's next solve is aimed this far past the event extrapolated from the last two, so
#: that it usually lands just beyond it and brentq starts from a bracket a few percent wide.
OVERSHOOT = 1.03


#: A step of the path at most multiplies the load by this: each solve starts near its answer.
MAX_GROWTH = 4.0


#: A solve that finds no equilibrium is retried halfway back this many times (a step 1/256 of
#: the first) before the path believes it: no equilibrium there, the part escapes.
STEP_HALVINGS = 8


#: The path's bracket of an event is narrowed by bisection to this fraction of its upper end
#: before brentq: every solve of the root search then starts within 2 % of its load.
NARROW = 0.02


#: The first step of the path changes some overlap by this fraction of the largest preload
#: overlap in the linear model (scale-free: the same physical load for a scaled case).
FIRST_STEP = 0.25


#: Relative residual of the event search's solves: far below tol.load_rtol, so that the margin
#: brentq sees is smooth to ~1e-10 and the multipliers of a load and of the same load scaled by
#: s agree to tol.multiplier_rtol.
EVENT_RTOL = 1e-11


def _margin_value(model, sol: Solution, which: str, d_limit):
    """> 0 while safe, <= 0 at the event: the smallest overlap over the largest preload overlap
    ("lift"), or the smallest remaining overlap to the stress-limited overlap, relative
    ("stress"; f <= f_limit ⇔ δ <= δ_limit at fixed geometry, Eq. 3–4; a flat pad at its
    equivalent force f + 3|M|/a0, Eq. 21.18), the smallest slip
    margin of a frictional contact ("first_slip", §19 Events: 1 − x, 1 − |T|/μN, 1 − |M|/M_lim),
    or 1 ("slip": the part slides where there is no equilibrium). A solve that found no
    equilibrium counts as past the event. A flat pad also lifts off at its rim when its rocking
    moment reaches f a0 / 3 (edge lift-off, docs/theory.md Eq. 21.6): its "lift" margin is also
    (f a0/3 − |M|) over its preload's f0 a0/3."""
    if not sol.converged:
        return -1.0
    if which == "lift":
        v = float(np.min(sol.delta)) / float(np.max(model.delta0))
        if sol.rocking is not None and model.a0 is not None:
            i = np.flatnonzero(np.isfinite(model.a0))
            f0 = model.law.force(model.delta0)[i]
            edge = (sol.forces[i] * model.a0[i] / 3 - sol.rocking[i]) / (f0 * model.a0[i] / 3)
            v = min(v, float(np.min(edge)))
        return v
    if which == "slip":
        return 1.0
    if which == "first_slip":
        marg = sol.slip_margins
        finite = marg[np.isfinite(marg)] if marg is not None else marg
        return 1.0 if finite is None or not len(finite) else float(min(np.min(finite), 1.0))
    delta = sol.delta
    if sol.rocking is not None and model.a0 is not None:   # a pad at f + 3|M|/a0 (Eq. 21.18)
        i = np.flatnonzero(np.isfinite(model.a0))
        delta = delta.copy()
        delta[i] = delta[i] + 3.0 * sol.rocking[i] / model.a0[i] / model.law.k_flat_of(i)
    return float(np.min((d_limit - delta) / d_limit))


def _next_multiplier(model, a, b, which, d_limit):
    """The event multiplier extrapolated along the path from two safe solutions a = (λa, sa),
    b = (λb, sb), λa < λb: each contact's overlap by its secant, the first to reach its event
    (0 for "lift", δ_lim for "stress"); inf when none approaches it."""
    (la, sa), (lb, sb) = a, b
    if which == "slip":
        return np.inf                  # no margin to extrapolate: the path grows the load
    if which == "first_slip":
        if sa.slip_margins is None or sb.slip_margins is None:
            return np.inf
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = (sb.slip_margins - sa.slip_margins) / (lb - la)
            ok = np.isfinite(rate) & (rate < 0) & np.isfinite(sb.slip_margins)
            cand = np.where(ok, sb.slip_margins / np.where(ok, -rate, 1.0), np.inf)
        return lb + float(np.min(cand))
    rate = (sb.delta - sa.delta) / (lb - la)
    with np.errstate(divide="ignore", invalid="ignore"):
        if which == "lift":
            cand = np.where(rate < 0, sb.delta / -rate, np.inf)
        else:
            cand = np.where(rate > 0, (d_limit - sb.delta) / rate, np.inf)
    return lb + float(np.min(cand))


class PathRecord:
    """The solves of one load case's event searches, shared between them (docs/theory.md §21,
    "The event search's shared path").

    Every search of a case follows the same equilibrium path λ ↦ q(λ) (the equilibrium at λ is
    a function of the pose, not of the way there: the contact laws, Cattaneo–Mindlin's
    included, have no history). ``solve(lam, start)`` is the case's solve (``EVENT_RTOL``),
    remembered by (λ to 12 digits, start), so that a search repeating another's steps costs
    nothing; :meth:`resume` lets a search start at the last recorded equilibrium before its
    event instead of at λ = 0 (the recorded equilibria are points of the same path).
    """

    def __init__(self, solve):
        self._solve = solve
        self._memo: dict = {}
        self.solved: dict[float, Solution] = {}

    def solve(self, lam, start):
        """The solve at λ warm-started from ``start``, remembered."""
        key = (float(f"{float(lam):.12e}"), id(start))
        got = self._memo.get(key)
        if got is not None and got[0] is start:        # (the start is kept: its id is unique)
            return got[1]
        sol = self._solve(lam, start)
        self._memo[key] = (start, sol)
        if sol.converged:
            self.solved[float(lam)] = sol
        return sol

    def resume(self, value, ref):
        """Where a search of the event with margin ``value`` starts: the recorded equilibria
        in increasing λ up to the first past the event (``value`` <= 0), as (lo, s_lo, prev,
        hi): lo the last safe one (0 and ``ref`` when none), prev the safe point before it
        ((λ, Solution) or None), hi the first past it (None: none recorded, the path goes on
        from lo). A failed solve is never taken as past the event here: only the search's own
        path decides that the part escapes."""
        lo, s_lo, prev, hi = 0.0, ref, None, None
        for lam in sorted(self.solved):
            s = self.solved[lam]
            if value(s) > 0:
                prev, lo, s_lo = (lo, s_lo), lam, s
            else:
                hi = lam
                break
        return lo, s_lo, prev, hi


def _path_to_event(model, solve, ref: Solution, which: str, d_limit, first: float,
                   resume=None):
    """Follow the equilibrium path λ ↦ q(λ) up from the unloaded pose until the event ``which``
    (docs/theory.md §11).

    Each solve is warm-started from the last safe one, and aimed ``OVERSHOOT`` past the event
    extrapolated from the last two (at most ``MAX_GROWTH`` times the last λ); a solve that finds
    no equilibrium is retried halfway back, ``STEP_HALVINGS`` times, before the failure is
    believed. The bracket is then narrowed by bisection along the path to ``NARROW`` of its
    upper end, so that brentq's solves all start close to their answer. ``resume`` (from
    :meth:`PathRecord.resume`) starts the path at a recorded equilibrium instead of λ = 0.

    Returns
    -------
    (lo, s_lo, hi, hit) or None
        The event lies in (lo, hi]; s_lo is the safe solution at lo; hit tells whether the upper
        end is past the event in equilibrium (True) or has no equilibrium (False). None: the
        path reaches MULTIPLIER_MAX safely.
    """
    def value(s):
        return _margin_value(model, s, which, d_limit)

    lo, s_lo, prev, hi = (0.0, ref, None, None) if resume is None else resume
    hit = hi is not None

    def aim():
        """The next λ after a safe solve at lo (None: lo is MULTIPLIER_MAX)."""
        if lo >= MULTIPLIER_MAX:
            return None
        nxt = np.inf if prev is None else _next_multiplier(model, prev, (lo, s_lo), which,
                                                            d_limit)
        lam = lo + OVERSHOOT * (nxt - lo) if np.isfinite(nxt) else MAX_GROWTH * lo
        lam = float(np.clip(lam, lo * (1 + NARROW), MAX_GROWTH * lo))
        return min(lam, MULTIPLIER_MAX)

    lam = min(first, MULTIPLIER_MAX) if lo == 0.0 else aim()
    if hi is None and lam is None:
        return None
    while hi is None:
        s = solve(lam, s_lo)
        halvings = 0
        while not s.converged and halvings < STEP_HALVINGS:
            halvings += 1
            lam = lo + 0.5 * (lam - lo)
            s = solve(lam, s_lo)
        if not s.converged:
            hi = lam                               # no equilibrium just above lo: it escapes
            break
        if value(s) <= 0:
            hi, hit = lam, True
            break
        prev, lo, s_lo = (lo, s_lo), lam, s
        lam = aim()
        if lam is None:
            return None
    while hi - lo > NARROW * hi:                   # bisect along the path
        mid = 0.5 * (lo + hi)
        s = solve(mid, s_lo)
        if s.converged and value(s) > 0:
            lo, s_lo = mid, s
        else:
            hi, hit = mid, s.converged
    return lo, s_lo, hi, hit


def find_multiplier(model, solve, ref: Solution, which: str, d_limit=None, first=1.0,
                    record: PathRecord | None = None, resume: bool = False):
    """The smallest λ in (0, MULTIPLIER_MAX] at which the event ``which`` happens on the loading
    path, or None when it is not reached below MULTIPLIER_MAX (and only then).

    "lift": some overlap reaches 0, or the part escapes (no equilibrium); "stress": some force
    reaches its limit, i.e. its overlap reaches δ_lim, while the part is held (an escape before
    it: None); with friction (§19) "first_slip": some contact is in full slip (or the part
    slides first), "slip": the part slides (no equilibrium). The path is followed from λ = 0
    (:func:`_path_to_event`), never jumped to: the answer is a property of the load's
    direction, so a load scaled by s has its multipliers
    divided by s, whether or not the full load has an equilibrium. The event is then located by
    brentq on the margin (:func:`_margin_value`) to ``tol.multiplier_rtol``, every solve warm-
    started from the safe end of the bracket and converged to ``EVENT_RTOL``.

    Parameters
    ----------
    model : ContactModel
    solve : callable
        ``solve(lam, start) -> Solution`` under λ times the case.
    ref : Solution
        The unloaded pose.
    which : {"lift", "stress", "first_slip", "slip"}
    d_limit : (m,) float, m, optional
        Stress-limited overlaps (for "stress").
    first : float
        The first multiplier tried (the path's scale: see :func:`analyze_case`).
    record : PathRecord, optional
        The case's shared solves (its ``solve`` is then used instead of ``solve``: a step
        another search of the case made is not solved again).
    resume : bool
        With ``record``: start the path at the last recorded equilibrium before the event
        (:meth:`PathRecord.resume`) instead of at λ = 0.

    Returns
    -------
    float or None
    """
    def value(s):
        return _margin_value(model, s, which, d_limit)

    if value(ref) <= 0:
        return 0.0
    if record is not None:
        solve = record.solve
    got = _path_to_event(model, solve, ref, which, d_limit, first,
                         None if record is None or not resume else record.resume(value, ref))
    if got is None:
        return None
    lo, s_lo, hi, hit = got
    if not hit and which == "stress":
        return None                   # the part escapes before any contact reaches its limit
    if lo == 0.0 and value(solve(tol.tiny_multiplier * hi, ref)) <= 0:
        return 0.0          # not even a millionth of the way is held (a free motion)
    v_lo = value(s_lo)
    try:
        lam = float(brentq(lambda x: value(solve(x, s_lo)) if x > lo else v_lo, lo, hi,
                           rtol=tol.multiplier_rtol, xtol=tol.multiplier_rtol * hi))
    except ValueError:        # hi re-solved from s_lo is safe after all: the bracket's end
        lam = hi
    return None if lam > MULTIPLIER_MAX else lam


def _first_multiplier(model, K, w, stable: bool) -> float:
    """The path's first step: the multiplier at which the linear model K⁻¹w changes some overlap
    by ``FIRST_STEP`` of the largest preload overlap (1 when K does not hold the part or the
    load does not move it); with friction also at most ``FIRST_STEP`` of the way to full slip
    of any contact, |K_t u| / (1.5 μN) (§19). Scale-free: a load scaled by s gets a first step
    divided by s."""
    if not stable or not np.any(w):
        return 1.0
    _, grad = overlaps(model, np.zeros(3), np.eye(3))
    q = np.linalg.solve(K, w)
    rate = float(np.max(np.abs(grad @ q)))
    fm = model.friction
    if fm is not None:
        rate = rate / float(np.max(model.delta0))
        g = np.concatenate([fm.d, np.cross(fm.r[:, None, :], fm.d)], axis=2)
        v = fm.k * (g @ q)                                   # no-slip force rate, (c, 2)
        muN = fm.mu * model.law.force(model.delta0)[fm.index]
        rate = max(rate, float(np.max(np.sqrt(np.sum(v * v, axis=1)) / (1.5 * muN))))
        return 1.0 if not np.isfinite(rate) or rate <= 0 else FIRST_STEP / rate
    if not np.isfinite(rate) or rate <= 0:
        return 1.0
    return FIRST_STEP * float(np.max(model.delta0)) / rate
