"""The msk verification cases (``cosim verify``), FDK included, pass: each runs here once."""

import pytest

from cosim.msk.verification import CASES


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.__name__)
def test_msk_case(case):
    rows = case()
    for row in rows if isinstance(rows, list) else [rows]:
        assert row.passed, row


def test_fdk_cases_are_registered():
    names = {c.__name__ for c in CASES}
    assert {"fdk_ligament_energy_gradient", "fdk_passive_flexion_sweep", "fdk_left_mirrors_right",
            "fdk_patella_passive_sweep", "fdk_patella_left_mirrors_right",
            "fdk_joint_agrees_with_alternation", "fdk_analytic_jacobian"} <= names
