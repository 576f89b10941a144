"""Error-controlled epochs through the study loop, with the analytic sphere-on-slab stages of
test_orchestrator_loop (Archard wear, no creep): both arms share the chosen boundaries, the
coupled arm (whose indentation is kept) and the fixed arm (whose indentation fades) get the
epochs their change of contact state asks for, the 7 Mc wear agrees with a 0.25 Mc uniform
schedule, an interrupted run resumes to the same boundaries and numbers, and wear sub-steps inside
coarse epochs equal the fine schedule in the fixed arm, and so do creep sub-steps (creep on).
With wear sub-steps the controller measures the change the new loads make (held loads): the
coupled arm's wear still agrees with the 0.25 Mc schedule, and an arm whose loads never change
gets epochs that grow to the maximum."""

import numpy as np
import pytest
from test_orchestrator_loop import analytic_stages

import orchestrator.study as study
from orchestrator.config import Arm, parse_config
from orchestrator.store import read_summary
from orchestrator.study import run_study

ADAPTIVE = """
name: analytic
schedule: {initial_epochs_cycles: [5.0e5, 5.0e5], end_cycles: 7.0e6, change_tolerance: 0.05,
           min_epoch_cycles: 1.0e5, max_epoch_cycles: 3.0e6}
output: {vtu: false}
"""


def _run(text, out, resume=False):
    return run_study(parse_config(text), text, out, resume=resume, progress=False,
                     stages=analytic_stages())


@pytest.fixture(scope="module")
def adaptive_run(tmp_path_factory):
    return _run(ADAPTIVE, tmp_path_factory.mktemp("adaptive"))


@pytest.fixture(scope="module")
def quarter_run(tmp_path_factory):
    return _run(QUARTER, tmp_path_factory.mktemp("quarter"))


def test_arms_share_boundaries_that_end_at_the_end(adaptive_run):
    c, f = read_summary(adaptive_run, "coupled"), read_summary(adaptive_run, "fixed")
    np.testing.assert_array_equal(c["cycles"], f["cycles"])
    lengths = np.diff(c["cycles"])
    assert c["cycles"][-1] == 7e6 and lengths[0] == lengths[1] == 5e5
    assert lengths.min() >= 1e5 and lengths.max() <= 3e6
    assert len(lengths) < 7e6 / 2.5e5


def test_wear_agrees_with_a_fine_fixed_schedule(adaptive_run, quarter_run):
    for arm in ("coupled", "fixed"):
        v = read_summary(adaptive_run, arm)["wear_volume_mm3"][-1]
        assert v == pytest.approx(read_summary(quarter_run, arm)["wear_volume_mm3"][-1],
                                  rel=0.01)


def _interrupted_and_resumed(config, tmp_path, monkeypatch, n_epochs):
    """Run ``config``, interrupted as its ``n_epochs``-th epoch starts, then resumed."""
    original, calls = study.run_epoch, []

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == n_epochs:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(study, "run_epoch", failing)
    with pytest.raises(KeyboardInterrupt):
        _run(config, tmp_path)
    monkeypatch.setattr(study, "run_epoch", original)
    return _run(config, tmp_path, resume=True)


def test_interrupted_run_resumes_to_the_same_schedule(adaptive_run, tmp_path, monkeypatch):
    results = _interrupted_and_resumed(ADAPTIVE, tmp_path, monkeypatch, 6)
    for arm in ("coupled", "fixed"):
        np.testing.assert_array_equal(read_summary(results, arm),
                                      read_summary(adaptive_run, arm))


SUBSTEPS = """
name: analytic
schedule: {boundaries_cycles: [0, 5.0e5, 1.0e6, 3.0e6, 5.0e6, 7.0e6],
           wear_substep_cycles: 2.5e5}
output: {vtu: false}
"""
QUARTER = """
name: analytic
schedule: {initial_epochs_cycles: [2.5e5], step_cycles: 2.5e5, end_cycles: 7.0e6}
output: {vtu: false}
"""


def test_wear_substeps_equal_the_fine_schedule_in_the_fixed_arm(quarter_run, tmp_path):
    """The fixed arm keeps the epoch-0 loads, so 0.25 Mc wear sub-steps inside the reference
    epochs are the same computation as a uniform 0.25 Mc schedule: same cumulative wear, creep
    and surface; the coupled arm re-runs its load source only at the 5 epoch starts."""
    sub = run_study(parse_config(SUBSTEPS), SUBSTEPS, tmp_path / "sub", progress=False,
                    stages=analytic_stages())
    fine = quarter_run
    s, f = read_summary(sub, "fixed"), read_summary(fine, "fixed")
    assert len(s) == 6 and len(f) == 29
    at = np.searchsorted(f["cycles"], s["cycles"])
    for col in ("wear_volume_mm3", "creep_volume_mm3", "worn_area_mm2"):
        np.testing.assert_allclose(s[col], f[col][at], rtol=1e-12, atol=1e-12)
    from orchestrator.store import read_epoch_group

    last_sub = read_epoch_group(sub, "fixed", 4)
    last_fine = read_epoch_group(fine, "fixed", 27)
    np.testing.assert_allclose(last_sub["surface"]["vertices"], last_fine["surface"]["vertices"],
                               rtol=0, atol=1e-15)
    assert last_sub["wear"]["@cycles"] == 2e6


CREEP_SUBSTEPS = """
name: analytic
schedule: {boundaries_cycles: [0, 5.0e5, 1.0e6], creep_substeps_per_decade: 2.0}
output: {vtu: false}
"""


def test_creep_substeps_equal_epochs_at_the_log_spaced_boundaries(tmp_path):
    """With creep on, creep sub-steps inside two 0.5 Mc epochs are the same computation in the
    fixed arm as epochs ending at the log-spaced boundaries N* 10^(k/2) themselves; and they are
    not the single-step result, whose first contact creeps for the whole 0.5 Mc."""
    import dataclasses

    from cosim.wear.creep import creep_onset_cycles
    from orchestrator.schedule import substep_boundaries

    base = analytic_stages()
    stages = dataclasses.replace(base, wear_settings=dataclasses.replace(base.wear_settings,
                                                                         creep=True))
    onset = creep_onset_cycles(stages.wear_settings.gait_frequency_Hz)
    bounds = np.union1d(substep_boundaries(0.0, 5e5, None, 2.0, onset),
                        substep_boundaries(5e5, 1e6, None, 2.0, onset))
    explicit = ("name: analytic\nschedule: {boundaries_cycles: ["
                + ", ".join(repr(float(b)) for b in bounds) + "]}\noutput: {vtu: false}\n")
    coarse = CREEP_SUBSTEPS.replace(", creep_substeps_per_decade: 2.0", "")

    def run(text, name):
        return run_study(parse_config(text), text, tmp_path / name, progress=False,
                         stages=stages)

    sub, fine, one = run(CREEP_SUBSTEPS, "sub"), run(explicit, "fine"), run(coarse, "one")
    s, f, o = (read_summary(r, "fixed") for r in (sub, fine, one))
    assert len(s) == 3 and len(f) == len(bounds)
    at = np.searchsorted(f["cycles"], s["cycles"])
    for col in ("wear_volume_mm3", "creep_volume_mm3"):
        np.testing.assert_allclose(s[col], f[col][at], rtol=1e-12, atol=1e-12)
    assert s["creep_volume_mm3"][-1] > 0
    assert abs(s["creep_volume_mm3"][-1] - o["creep_volume_mm3"][-1]) > 1e-3 * o[
        "creep_volume_mm3"][-1]


HELD = """
name: analytic
schedule: {initial_epochs_cycles: [5.0e5, 5.0e5], end_cycles: 7.0e6, change_tolerance: 0.05,
           min_epoch_cycles: 1.0e5, max_epoch_cycles: 3.0e6, wear_substep_cycles: 2.5e5}
output: {vtu: false}
"""


@pytest.fixture(scope="module")
def held_run(tmp_path_factory):
    return _run(HELD, tmp_path_factory.mktemp("held"))


def test_held_loads_control_keeps_the_coupled_wear_of_the_fine_schedule(held_run, quarter_run):
    """The coupled load source presses the sphere 0.1 mm into the current surface, so its loads
    follow the wear closely: the controller shortens the load epochs below the initial 0.5 Mc,
    and the 7 Mc wear of both arms stays within 1 % of loads and surface renewed every 0.25 Mc
    (holding the reference epochs' loads instead loses 31 % in the coupled arm)."""
    c = read_summary(held_run, "coupled")
    assert np.diff(c["cycles"])[2:].max() < 5e5
    for arm in ("coupled", "fixed"):
        v = read_summary(held_run, arm)["wear_volume_mm3"][-1]
        assert v == pytest.approx(read_summary(quarter_run, arm)["wear_volume_mm3"][-1],
                                  rel=0.01)


def test_unchanging_loads_grow_the_epochs_to_the_maximum(quarter_run, tmp_path):
    """The fixed arm alone never recomputes its loads: no load change, so each epoch doubles up
    to max_epoch_cycles (0.5, 0.5, 1, 2, 3 Mc) and, its 0.25 Mc sub-steps being the fine
    schedule's steps, its wear equals the uniform 0.25 Mc schedule's."""
    results = run_study(parse_config(HELD), HELD, tmp_path, arms=[Arm.FIXED], progress=False,
                        stages=analytic_stages())
    f = read_summary(results, "fixed")
    np.testing.assert_array_equal(f["cycles"], [0, 5e5, 1e6, 2e6, 4e6, 7e6])
    q = read_summary(quarter_run, "fixed")
    at = np.searchsorted(q["cycles"], f["cycles"])
    np.testing.assert_allclose(f["wear_volume_mm3"], q["wear_volume_mm3"][at], rtol=1e-12)


def test_held_loads_control_resumes_to_the_same_schedule(held_run, tmp_path, monkeypatch):
    """On resume the held-load change of the stored epochs is recomputed from their stored
    surfaces and loads; the analytic contact is exact, so the boundaries continue the same."""
    results = _interrupted_and_resumed(HELD, tmp_path, monkeypatch, 9)
    for arm in ("coupled", "fixed"):
        r, u = read_summary(results, arm), read_summary(held_run, arm)
        np.testing.assert_array_equal(r["cycles"], u["cycles"])
        np.testing.assert_allclose(r["wear_volume_mm3"], u["wear_volume_mm3"], rtol=1e-12)


def test_compartment_volume_control_keeps_the_coupled_wear_of_the_fine_schedule(quarter_run,
                                                                              tmp_path):
    """The same held-loads control measured by the compartments' wear volume
    (``change_measure: compartment_volume``): the sphere's loads follow the wear, so the load
    epochs still shorten below 0.5 Mc, and both arms' 7 Mc wear stays within 1 % of loads and
    surface renewed every 0.25 Mc."""
    text = HELD.replace("wear_substep_cycles: 2.5e5", "wear_substep_cycles: 2.5e5,\n"
                        "           change_measure: compartment_volume")
    results = _run(text, tmp_path)
    assert np.diff(read_summary(results, "coupled")["cycles"])[2:].max() < 5e5
    for arm in ("coupled", "fixed"):
        v = read_summary(results, arm)["wear_volume_mm3"][-1]
        assert v == pytest.approx(read_summary(quarter_run, arm)["wear_volume_mm3"][-1],
                                  rel=0.01)
