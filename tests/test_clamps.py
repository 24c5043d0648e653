"""Contact roles (docs/theory.md §21): locators and clamps in the grasp/1 reader and the model,
in K (an ideal clamp drops its normal spring, an actuator spring in series, a locked clamp is a
locator), under load (an ideal clamp's force stays constant) and in analyze's JSON."""

import copy

import numpy as np
import pytest

from hertzfix.errors import InvalidGrasp
from hertzfix.mechanics.formats import grasp_from_dict, grasp_to_dict


def box_dict(role_top="clamp", **top):
    """A 40 x 30 x 20 mm aluminium box on 3-2-1 steel spheres (R 5 mm) and one top contact."""
    def c(p, n, force, **extra):
        d = {"point": p, "normal": n,
             "part_curvature": {"principal": [0, 0],
                                "directions": [[1, 0, 0], [0, 1, 0]] if abs(n[2]) else
                                ([[0, 1, 0], [0, 0, 1]] if abs(n[0]) else
                                 [[1, 0, 0], [0, 0, 1]])},
             "finger": {"shape": "sphere", "radius": 0.005, "material": "bearing-steel"},
             "force": force}
        d.update(extra)
        return d
    contacts = [c([-0.01, -0.01, -0.01], [0, 0, 1], 10.0),
                c([0.015, -0.01, -0.01], [0, 0, 1], 10.0),
                c([0.0, 0.01, -0.01], [0, 0, 1], 10.0),
                c([-0.02, -0.005, 0.0], [1, 0, 0], 5.0), c([-0.02, 0.008, 0.0], [1, 0, 0], 5.0),
                c([0.0, -0.015, 0.0], [0, 1, 0], 5.0),
                c([0.0, 0.0, 0.01], [0, 0, -1], 30.0, role=role_top, **top)]
    return {"format": "hertzfix.grasp/1", "part": {"material": "aluminium-6061"},
            "contacts": contacts}


def test_roles_read_and_round_trip():
    g = grasp_from_dict(box_dict(actuator_stiffness=2e7))
    assert g.role.tolist() == ["locator"] * 6 + ["clamp"]
    assert g.actuator_stiffness.tolist() == [0.0] * 6 + [2e7]
    assert g.locked.tolist() == [False] * 7
    back = grasp_from_dict(grasp_to_dict(g))
    assert back.role.tolist() == g.role.tolist()
    assert np.array_equal(back.actuator_stiffness, g.actuator_stiffness)
    g2 = grasp_from_dict(box_dict(locked=True))
    assert g2.locked.tolist() == [False] * 6 + [True]
    assert grasp_from_dict(grasp_to_dict(g2)).locked.tolist() == g2.locked.tolist()
    # today's grasps: all locators, no role field written
    plain = grasp_from_dict(box_dict(role_top="locator"))
    assert plain.role.tolist() == ["locator"] * 7
    assert "role" not in grasp_to_dict(plain)["contacts"][6]


@pytest.mark.parametrize("change, message", [
    ({"role": "vise"}, "contact 6: role must be 'locator' or 'clamp'"),
    ({"actuator_stiffness": -1.0}, "contact 6: actuator_stiffness must be >= 0 N/m"),
    ({"locked": "yes"}, "contact 6: locked must be true or false"),
    ({"force": None, "overlap": 1e-6}, "contact 6: a clamp is set by its 'force'"),
    ({"force": None}, "contact 6: a clamp needs its 'force'"),
    ({"locked": True, "actuator_stiffness": 1e7}, "contact 6: a locked clamp has no actuator"),
    ({"role": "locator", "locked": True}, "contact 6: 'locked' is a clamp's field"),
])
def test_bad_role_fields_are_refused_in_one_line(change, message):
    d = box_dict()
    top = d["contacts"][6]
    top.update(change)
    for k in [k for k, v in change.items() if v is None]:
        del top[k]
    with pytest.raises(InvalidGrasp, match=message.replace("(", r"\(")) as err:
        grasp_from_dict(copy.deepcopy(d), require_preload=False)
    assert "\n" not in str(err.value)
