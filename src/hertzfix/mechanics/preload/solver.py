"""The Clarabel call of every conic program: tight settings, one retry, failures as SolverFailed."""

from __future__ import annotations

import importlib
import sys
import types
import warnings

from hertzfix.errors import SolverFailed

__all__ = ["CLARABEL_SETTINGS", "CLARABEL_RETRY", "clarabel_solve", "compile_for_clarabel",
           "import_cvxpy"]

#: Clarabel settings of the first attempt. The default gaps (1e-8) leave forces accurate to only
#: ~1e-6 of the scale on these small, O(1)-scaled problems; 1e-10 costs one or two iterations.
CLARABEL_SETTINGS = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
#: Second attempt after a failure: more iterations, the default (looser) gaps, more equilibration.
CLARABEL_RETRY = dict(max_iter=1000, tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8,
                      equilibrate_max_iter=50)


def import_cvxpy():
    """The cvxpy module, imported with ``scipy.stats`` deferred: ~0.8–1.2 s of cvxpy's ~1.2–2 s
    import (cvxpy 1.9.3), paid by every command that solves a preload.

    cvxpy 1.9.3 imports ``scipy.stats.entropy`` at module level, for the numeric value of one atom
    (quantum_rel_entr) that hertzfix never builds, and nothing else of scipy.stats; importing
    scipy.stats builds its ~130 distribution objects. While cvxpy's modules run, ``scipy.stats``
    is a stand-in (:class:`_DeferredStats`) whose ``entropy`` imports the real module when
    called; asked for any other name, it imports the real module and answers from it. It is
    removed from ``sys.modules`` afterwards, so any later ``import scipy.stats`` is the real
    module. Where scipy.stats or cvxpy is already imported, this is a plain ``import cvxpy``.
    cvxpy 1.9.4 no longer imports scipy.stats: the stand-in then goes unused."""
    if "cvxpy" in sys.modules or "scipy.stats" in sys.modules:
        import cvxpy

        return cvxpy
    stand_in = _DeferredStats("scipy.stats")
    sys.modules["scipy.stats"] = stand_in
    try:
        import cvxpy
    finally:
        if sys.modules.get("scipy.stats") is stand_in:
            del sys.modules["scipy.stats"]
    return cvxpy


def _real_stats():
    """The real scipy.stats, imported now if it was not (the stand-in taken out first)."""
    if isinstance(sys.modules.get("scipy.stats"), _DeferredStats):
        del sys.modules["scipy.stats"]
    return importlib.import_module("scipy.stats")


class _DeferredStats(types.ModuleType):
    """``scipy.stats`` while cvxpy is imported (:func:`import_cvxpy`): ``entropy`` and every
    other name are the real module's, which is imported at the first use."""

    @staticmethod
    def entropy(*args, **kwargs):
        return _real_stats().entropy(*args, **kwargs)

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(_real_stats(), name)


def compile_for_clarabel(prob) -> None:
    """Canonicalize a DPP cvxpy problem for Clarabel now (cvxpy caches the map from its
    Parameters to the solver's data on the problem: its first solve then skips the ~0.05 s this
    takes for the preload programs). Parameters without a value get a placeholder of their
    declared kind (identity if PSD, ones if nonneg, else zeros): the canonical form does not
    depend on the values, which every solve sets. No solve is done."""
    import numpy as np

    cp = import_cvxpy()
    for p in prob.parameters():
        if p.value is None:
            p.value = (np.eye(p.shape[0]) if p.attributes.get("PSD")
                       else np.ones(p.shape) if p.attributes.get("nonneg")
                       else np.zeros(p.shape))
    prob.get_problem_data(solver=cp.CLARABEL)


def clarabel_solve(prob, what: str):
    """Solve a cvxpy problem with Clarabel: CLARABEL_SETTINGS, then once CLARABEL_RETRY; each
    time with a new solver (no warm start), so the answer depends on the problem alone, not on
    what this process solved before.

    The retry (more iterations, more equilibration, the standard gaps) follows a failure or an
    inaccurate ("almost solved") result; an inaccurate status that survives it is left to the
    caller to report (it keeps the better of the two solutions: the retry's).

    Parameters
    ----------
    prob : cvxpy.Problem
    what : str
        The program's name for the error message.

    Returns
    -------
    str
        The cvxpy status: optimal, optimal_inaccurate, infeasible or infeasible_inaccurate.

    Raises
    ------
    SolverFailed
        Both attempts failed, with a hint on units and scaling.
    """
    cp = import_cvxpy()   # hertzfix.mechanics.preload's LP check does not need it

    attempts = [CLARABEL_SETTINGS, CLARABEL_RETRY]
    last = None
    for k, opts in enumerate(attempts):
        try:
            # cvxpy's generic "may be inaccurate" warning is ignored: the callers report the
            # duality gap instead. warm_start=False: a new Clarabel solver each time (cvxpy's
            # default updates the last one's, whose answer then depends, at ~1e-10, on what
            # it solved before)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=cp.CLARABEL, warm_start=False, **opts)
        except cp.SolverError as exc:
            last = str(exc)
            continue
        if prob.status == cp.OPTIMAL_INACCURATE and k + 1 < len(attempts):
            last = "inaccurate"
            continue
        if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE,
                           cp.INFEASIBLE_INACCURATE):
            return prob.status
        last = f"status {prob.status}"
    raise SolverFailed(
        f"Clarabel failed on the {what} ({last}) twice, the second time with max_iter=1000; "
        "hint: check that forces and lengths are in SI units and the contacts are not "
        "degenerate, or scale the inputs (pass length=...)"
    )
