"""The ``hertzfix.analysis/1`` format: a grasp's analysis (output of ``hertzfix analyze --json``).

The fields are described in docs/formats.md.
"""

from __future__ import annotations

import math

from hertzfix.mechanics.grasp import Analysis, motions_to_dict

__all__ = ["ANALYSIS_FORMAT", "analysis_to_dict", "epsilon_to_dict"]

ANALYSIS_FORMAT = "hertzfix.analysis/1"

def analysis_to_dict(a: Analysis, epsilon=None) -> dict:
    """The ``hertzfix.analysis/1`` object of an analysis (every field docs/formats.md lists).

    Parameters
    ----------
    a : Analysis
        From :func:`hertzfix.mechanics.grasp.analyze`.
    epsilon : Epsilon, optional
        Its Ferrari–Canny ε (:func:`hertzfix.mechanics.epsilon.grasp_epsilon`): adds the
        ``epsilon`` field (:func:`epsilon_to_dict`; absent when not given).

    Returns
    -------
    dict
        JSON-ready: lists of floats, None where a number is unknown or infinite.
    """
    quality = {"scaled_lambda_min": a.scaled_lambda_min, "length": a.length, "k0": a.k0}
    if a.natural_frequencies is not None:
        quality["natural_frequencies_hz"] = a.natural_frequencies.tolist()
        quality["lowest_frequency_hz"] = float(a.natural_frequencies[0])
    out = {
        "format": ANALYSIS_FORMAT,
        "K": a.K.tolist(), "K_first_order": a.K_first_order.tolist(),
        "K_second_order": a.K_second_order.tolist(), "K_scaled": a.K_scaled.tolist(),
        "eigenvalues": a.eigenvalues.tolist(),
        "stable_first_order": a.stable_first_order, "stable": a.stable,
        "equilibrium_residual": a.equilibrium_residual.tolist(),
        "equilibrium_relative": a.equilibrium_relative,
        "quality": quality,
        "second_order_indicators": {"psi_bar_norm": a.psi_bar_norm,
                                    "destabilizing_lambda": a.destabilizing_lambda},
        "contacts": [_contact_dict(c) for c in a.contacts],
        # the motions K does not hold (empty when stable): free and unstable twists, named
        "free_motions": motions_to_dict(a.free_motions),
    }
    if epsilon is not None:
        out["epsilon"] = epsilon_to_dict(epsilon)
    return out


def epsilon_to_dict(e) -> dict:
    """The ``epsilon`` object of ``hertzfix.analysis/1`` (docs/theory.md §20, docs/formats.md):
    value (N per N of total normal force), unit, torque_scale_m ℓ, edges, force_closure,
    weakest_direction (unit 6-vector (force, torque/ℓ), the load resisted worst), facets and,
    without force closure, the reason (null with it)."""
    return {"value": float(e.eps), "unit": "N per N of total normal force",
            "torque_scale_m": float(e.length), "edges": int(e.edges),
            "force_closure": bool(e.force_closure),
            "weakest_direction": [float(x) for x in e.weakest_direction],
            "facets": int(e.facets), "reason": e.reason or None}


def _num(x):
    """A float for JSON, None where it is unknown or infinite (e.g. r_rel1 of a line contact)."""
    return float(x) if x is not None and math.isfinite(x) else None


def _contact_dict(c) -> dict:
    out = {
        "overlap": c.overlap, "force": c.force, "stiffness": c.stiffness,
        "gradient": c.gradient.tolist(), "hessian": c.hessian.tolist(),
        "law": c.law, "r_rel": [_num(r) for r in c.r_rel], "eccentricity": c.eccentricity,
        "semi_axes": list(c.semi_axes), "p_max": _num(c.p_max),
        # interfaces C: stress ratio to first yield / SF, null where a body's yield is unknown
        "stress_ratio": _num(c.stress_ratio),
        "stress_ratios": {"part": _num(c.stress_ratios[0]), "finger": _num(c.stress_ratios[1])},
        "governing": c.governing, "criterion": c.criterion, "safety_factor": c.safety_factor,
        "stress_factor": _num(c.stress_factor), "depth_of_max_m": _num(c.depth_of_max),
        "force_limit": _num(c.force_limit), "force_limit_stress": _num(c.force_limit_stress),
        "force_limit_validity": _num(c.force_limit_validity), "limit": c.limit,
        "a_over_r": c.a_over_r, "valid": c.valid,
        "a_over_r_rel2": c.a_over_r_rel2, "a_over_r_body": c.a_over_r_body,
        "hertz_valid": c.hertz_valid,
        "contact_type": c.contact_type,
        "delta_L_finger": c.delta_L_finger, "delta_L_part": c.delta_L_part,
        # friction (docs/theory.md §17): μ, the Mindlin springs along the ellipse's axes
        "friction": c.friction,
        "tangential_stiffness": list(c.tangential_stiffness),
        "tangential_directions": c.tangential_directions.tolist(),
        "torsional_stiffness": _num(c.torsional_stiffness),
        "tangential_force": c.tangential_force.tolist(),
        "friction_ratio": _num(c.friction_ratio),
        # roles and flat pads (docs/theory.md §21): a clamp's force is its set "force"
        "role": c.role, "actuator_stiffness": c.actuator_stiffness, "locked": c.locked,
        "contact_stiffness": _num(c.contact_stiffness),
        "rocking_stiffness": _num(c.rocking_stiffness),
        "liftoff_moment": _num(c.liftoff_moment),
    }
    if c.line is not None:
        out["line"] = dict(c.line)
    return out
