"""Muscles of a subject's OpenSim model on the cosim leg (skips without the reference data)."""

import re
from dataclasses import replace

import pytest

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.model import build_model
from cosim.msk.model_description import load_model_description
from cosim.msk.muscles.geometry import muscle_geometry
from cosim.msk.osim.muscles import osim_muscles, subject_model_settings, with_osim_muscles
from cosim.msk.osim.reader import read_osim
from cosim.msk.subject.osim_settings import subject_settings_from_osim

NEUTRAL = (0.0, 0.0, 0.0, 0.0, 0.03, 0.0)


@pytest.fixture(scope="module")
def gc5(shared_file):
    return read_osim(shared_file("kneeloads/PS/model/GC5.osim"))


def test_gc5_left_leg_muscles_keep_their_lengths_at_the_anatomical_pose(gc5):
    """At the zero pose the mapped straight paths have OpenSim's lengths to round-off (every
    point placed through both models' forward kinematics and the left-right mirror)."""
    sub = subject_settings_from_osim(gc5, Side.LEFT)
    d = load_model_description().scaled(75.0, None, sub["segment_lengths_m"],
                                        sub["joint_locations_m"])
    mapping = osim_muscles(gc5, Side.LEFT, d, NEUTRAL)
    assert len(mapping.muscles) == 40 and mapping.unmapped == ()
    lm = build_model(with_osim_muscles(d, gc5, Side.LEFT, NEUTRAL), NEUTRAL)
    geo = muscle_geometry(lm, lm.model.createData(), lm.neutral_q())
    zero = {c: 0.0 for c in gc5.coordinates}
    wrapped = {int(w.group.split(":")[0]) for w, on in zip(lm.wraps, geo.wrap_active,
                                                           strict=True) if on}
    checked = 0
    for k, name in enumerate(lm.muscle_names):
        if k in wrapped:
            continue
        assert geo.lengths[k] == pytest.approx(gc5.path_length(gc5.muscles[name + "_l"], zero),
                                               abs=1e-9), name
        checked += 1
    assert checked >= 25
    sol = lm.muscle_names.index("soleus")
    assert lm.architecture.tendon_slack_length_m[sol] == pytest.approx(
        gc5.muscles["soleus_l"].tendon_slack_length_m)
    # the mapped evertor everts, the brim wrap lifts the iliacus' hip-flexion moment arm
    arms = geo.moment_arms
    assert arms[lm.index("subtalar_angle"), lm.muscle_names.index("perlong")] < -0.01
    assert arms[lm.index("hip_flexion"), lm.muscle_names.index("iliacus")] > 0.03


def test_dm_loads_fully_with_its_ellipsoids(shared_file):
    """DM.osim (OpenSim-JAM, right knee): every right-leg muscle maps, its ellipsoid wraps
    included, and the straight (unwrapped) paths keep OpenSim's lengths at the zero pose."""
    path = shared_file("kneeloads/DM/DM.osim")
    dm = read_osim(path)
    sub = subject_model_settings(path, Side.RIGHT)
    d = load_model_description().scaled(70.0, None, sub["segment_lengths_m"],
                                        sub["joint_locations_m"])
    mapping = osim_muscles(dm, Side.RIGHT, d, NEUTRAL)
    assert mapping.unmapped == ()
    assert len(mapping.muscles) == sum(n.endswith("_r") for n in dm.muscles)
    kinds = {w.kind.value for m in mapping.muscles for w in m.wraps}
    assert kinds == {"cylinder", "ellipsoid"}
    lm = build_model(with_osim_muscles(d, dm, Side.RIGHT, NEUTRAL), NEUTRAL)
    geo = muscle_geometry(lm, lm.model.createData(), lm.neutral_q())
    zero = {c: 0.0 for c in dm.coordinates}
    wrapped = {int(w.group.split(":")[0]) for w, on in zip(lm.wraps, geo.wrap_active,
                                                           strict=True) if on}
    straight = [k for k in range(lm.n_muscles) if k not in wrapped]
    assert len(straight) >= 30
    for k in straight:
        name = lm.muscle_names[k]
        assert geo.lengths[k] == pytest.approx(dm.path_length(dm.muscles[name + "_r"], zero),
                                               abs=1e-9), name


def _with_torus(shared_file, tmp_path, torus_fields: str, quadrant: str = "all"):
    """GC5.osim with its first left-leg cylinder turned into a WrapTorus with the fields."""
    text = shared_file("kneeloads/PS/model/GC5.osim").read_text()
    first = re.search(r'<WrapCylinder name="\w+_l"', text).start()   # a left-leg cylinder
    end = text.index("</WrapCylinder>", first)
    body = text[first + len("<WrapCylinder"):end]
    body = re.sub(r"<radius>.*?</radius>", torus_fields, body)
    body = re.sub(r"<quadrant>.*?</quadrant>", f"<quadrant>{quadrant}</quadrant>", body)
    bad = tmp_path / "torus.osim"
    bad.write_text(text[:first] + "<WrapTorus" + body + "</WrapTorus>"
                   + text[end + len("</WrapCylinder>"):])
    return read_osim(bad)


def test_bad_torus_names_muscle_and_file(shared_file, tmp_path):
    """A torus without its radii, or with a quadrant, stops with one error naming the muscle
    and the file; a well-formed one maps onto a cosim torus (ring = outer, tube = inner)."""
    with pytest.raises(InputError, match=r"torus.osim: muscle '\w+_l': wrap object .* is a "
                                         r"WrapTorus: it needs 0 < inner_radius < outer"):
        osim_muscles(_with_torus(shared_file, tmp_path, ""), Side.LEFT,
                     load_model_description())
    fields = "<inner_radius>0.01</inner_radius><outer_radius>0.04</outer_radius>"
    osim = _with_torus(shared_file, tmp_path, fields)
    mapping = osim_muscles(osim, Side.LEFT, load_model_description())
    tori = [w for m in mapping.muscles for w in m.wraps if w.kind.value == "torus"]
    assert tori and all(w.radius_m == 0.01 and w.ring_radius_m == 0.04 for w in tori)
    with pytest.raises(InputError, match=r"WrapTorus with quadrant '\+x'"):
        osim_muscles(_with_torus(shared_file, tmp_path, fields, "+x"), Side.LEFT,
                     load_model_description())


def test_unsupported_wrap_names_muscle_and_file(shared_file, tmp_path):
    """An obstacle-set wrap (``WrapCylinderObst``, not supported) stops with one error naming
    the muscle, the wrap and the file."""
    text = shared_file("kneeloads/PS/model/GC5.osim").read_text()
    first = re.search(r'<WrapCylinder name="\w+_l"', text).start()
    end = text.index("</WrapCylinder>", first)
    bad = tmp_path / "obstacle.osim"
    bad.write_text(text[:first] + "<WrapCylinderObst" + text[first + len("<WrapCylinder"):end]
                   + "</WrapCylinderObst>" + text[end + len("</WrapCylinder>"):])
    with pytest.raises(InputError, match=r"obstacle.osim: muscle '\w+_l': wrap object .* is a "
                                         r"WrapCylinderObst: only cylinders, spheres, "
                                         r"ellipsoids and tori"):
        osim_muscles(read_osim(bad), Side.LEFT, load_model_description())


def test_subject_model_from_a_study_config(tmp_path, shared_file):
    """``subject.model`` resolves from the config folder and reaches the msk settings: the
    study's model carries GC5's muscles and joint centres."""
    from orchestrator.config import load_config
    from orchestrator.stages import build_stages

    gc5 = shared_file("kneeloads/PS/model/GC5.osim")
    data = gc5.parents[3]
    f = tmp_path / "study.yaml"
    f.write_text(f"name: t\nimplant: {{side: left}}\nsubject: {{trial_source: grand_challenge, "
                 f"data_dir: {data}, model: {gc5}}}\nload: {{source: msk}}\n")
    config, _ = load_config(f)
    assert config.subject.model.resolve() == gc5.resolve()
    settings = build_stages(config).loads.options.msk
    expected = subject_model_settings(gc5.resolve(), Side.LEFT)
    assert settings.osim_model_path == expected["osim_model_path"]
    assert settings.joint_locations_m == expected["joint_locations_m"]


def test_muscles_on_unknown_bodies_are_reported(gc5):
    """A muscle with a point on a body that has no cosim segment is listed, not dropped."""
    from dataclasses import replace

    mus = gc5.muscles["glmax1_l"]
    moved = replace(mus, path=(replace(mus.path[0], body="torso"),) + mus.path[1:])
    osim = replace(gc5, muscles={**gc5.muscles, "glmax1_l": moved})
    mapping = osim_muscles(osim, Side.LEFT, load_model_description())
    assert mapping.unmapped == ("glmax1_l: bodies ['torso'] have no cosim segment",)
    assert "glmax1" not in {m.name for m in mapping.muscles} and len(mapping.muscles) == 39


def test_two_surfaces_on_one_piece_chain_with_exact_moment_arms(gc5):
    """GC5's gastrocnemii cross a shank and a condyle cylinder on one path piece: both act, in
    path order, the path is at least as long as over either surface alone, and the moment arms
    equal central differences of the lengths (1e-6 m) at 10 deg dorsiflexion. (Their path is
    one piece, origin to calcaneus.)"""
    import numpy as np

    from cosim.msk.muscles.geometry import _wrap, muscle_lengths

    d = load_model_description().scaled(75.0)
    lm = build_model(with_osim_muscles(d, gc5, Side.LEFT, NEUTRAL), NEUTRAL)
    q = lm.neutral_q()
    q[lm.index("ankle_angle")] = np.deg2rad(10.0)
    data = lm.model.createData()
    geo = muscle_geometry(lm, data, q)
    for name in ("gasmed", "gaslat"):
        k = lm.muscle_names.index(name)
        mine = [i for i, w in enumerate(lm.wraps) if w.group.startswith(f"{k}:")]
        assert geo.wrap_active[mine].sum() == 2, name
        seg = lm.wraps[mine[0]].segment
        pa, pb = geo.points[lm.segment_from[seg]], geo.points[lm.segment_to[seg]]
        alone = max(_wrap(lm.wraps[i], data.oMi[lm.wraps[i].joint], pa, pb).length_m
                    for i in mine)
        assert geo.lengths[k] >= alone - 1e-12, name
    h = 1e-6
    fd = np.zeros_like(geo.moment_arms)
    for j in range(lm.nq):
        e = np.zeros(lm.nq)
        e[j] = h
        fd[j] = -(muscle_lengths(lm, q + e) - muscle_lengths(lm, q - e)) / (2 * h)
    cols = [lm.muscle_names.index(n) for n in ("gasmed", "gaslat")]
    np.testing.assert_allclose(geo.moment_arms[:, cols], fd[:, cols], atol=1e-6)


def test_vectorised_cylinder_miss_test_skips_only_misses(gc5):
    """The vectorised contact test that lets ``muscle_geometry`` skip cylinders flags no
    cylinder that the exact wrap finds in contact (GC5's 43 candidates over random poses of
    the hip, knee and ankle), and skips most of the others."""
    import numpy as np

    from cosim.msk.muscles.geometry import _cylinders_missed, _wrap

    d = load_model_description().scaled(75.0)
    lm = build_model(with_osim_muscles(d, gc5, Side.LEFT, NEUTRAL), NEUTRAL)
    data = lm.model.createData()
    rng = np.random.default_rng(14)
    skipped = cylinders = 0
    for _ in range(20):
        q = lm.neutral_q()
        for name, lo, hi in (("hip_flexion", -0.4, 0.8), ("hip_adduction", -0.2, 0.2),
                             ("knee_flexion", -1.2, 0.0), ("ankle_angle", -0.4, 0.3)):
            q[lm.index(name)] = rng.uniform(lo, hi)
        geo = muscle_geometry(lm, data, q)
        missed = _cylinders_missed(lm, data, geo.points)
        for k, w in enumerate(lm.wraps):
            pa, pb = geo.points[lm.segment_from[w.segment]], geo.points[lm.segment_to[w.segment]]
            exact = _wrap(w, data.oMi[w.joint], pa, pb).active
            assert not (missed[k] and exact), lm.muscle_names[int(w.group.split(":")[0])]
            skipped += int(missed[k])
            cylinders += int(w.kind.value == "cylinder")
    assert skipped > cylinders / 2


def test_gc5_tendons_are_compliant_and_keep_swing_fibres_physiological(gc5):
    """GC5's Millard muscles have compliant tendons where ``ignore_tendon_compliance`` is false
    (23 of 40 a leg: those whose tendon is longer than the fibre, Rajagopal's rule): the
    rectus femoris at 70 degrees of knee flexion (hip, ankle at 0), which a rigid tendon of
    GC5's slack length stretches to 1.5 l_opt (passive force 0.3 F0; 1.8 l_opt and about F0
    before the held patella followed GC5's, ``fit_patellar_track``), shares the stretch with
    its tendon: the fibre shorter by more than 0.1 l_opt, fibre and tendon forces equal."""
    import numpy as np

    from cosim.msk.model import tibiofemoral_q
    from cosim.msk.muscles.hill import fibre_state, rigid_tendon_forces, tendon_force_length

    assert sum(m.compliant_tendon for n, m in gc5.muscles.items() if n.endswith("_r")) == 23
    sub = subject_settings_from_osim(gc5, Side.RIGHT)
    d = load_model_description().scaled(75.0, None, sub["segment_lengths_m"],
                                        sub["joint_locations_m"])
    lm = build_model(with_osim_muscles(d, gc5, Side.RIGHT, NEUTRAL), NEUTRAL)
    arch = lm.architecture
    assert arch.compliant_tendon.tolist() == [gc5.muscles[n + "_r"].compliant_tendon
                                              for n in lm.muscle_names]
    generic = build_model(neutral_pose=NEUTRAL).architecture
    assert not generic.compliant_tendon.any()
    # the passive curve reaches F0 at the file's 70 % strain (Millard), the generic at Thelen's
    np.testing.assert_array_equal(arch.passive_strain, 0.7)
    np.testing.assert_array_equal(generic.passive_strain, generic.curves.passive_strain)
    q = lm.neutral_q().copy()
    flexion = np.deg2rad(70.0)
    q[lm.tibiofemoral] = tibiofemoral_q(np.array([flexion, *NEUTRAL[1:]]))
    q[lm.patellofemoral] = lm.held_patella(np.array([flexion]))[0]
    length = muscle_geometry(lm, lm.model.createData(), q, jacobians=False).lengths
    k = lm.muscle_names.index("recfem")
    rigid = replace(arch, compliant_tendon=None)
    l_rigid = fibre_state(rigid, length, 0 * length)[0][k]
    assert l_rigid > 1.45
    assert rigid_tendon_forces(rigid, length, 0 * length)[1][k] > 0.25 * arch.max_force_N[k]
    l_norm, _, cos_a = fibre_state(arch, length, 0 * length)
    assert 1.0 < l_norm[k] < l_rigid - 0.1   # the tendon takes part of the stretch
    _, passive = rigid_tendon_forces(arch, length, 0 * length)
    strain = (length[k] - l_norm[k] * arch.optimal_fiber_length_m[k] * cos_a[k]) \
        / arch.tendon_slack_length_m[k] - 1.0
    assert passive[k] == pytest.approx(arch.max_force_N[k] * tendon_force_length(strain),
                                       rel=1e-9)


def test_held_patella_follows_the_subject_models_patella(gc5, shared_file):
    """GC5's patella moves with its knee angle (a coupled joint): the held track fitted to it
    follows its patellar points over 0-90 deg within a few mm, and the vastus lateralis then
    lengthens by 40-50 mm from 0 to 60 deg of flexion
    (OpenSim 4.6 on GC5.osim: 44.0 mm, benchmarks/knee_axis_travel.py; the default track:
    61.8 mm). DM.osim's 6-DOF patella is held at its default (it does not move with the knee
    angle): no fit, the description's track stays."""
    import numpy as np

    from cosim.msk.model import tibiofemoral_q
    from cosim.msk.muscles.geometry import muscle_lengths
    from cosim.msk.osim.muscles import fit_patellar_track

    sub = subject_settings_from_osim(gc5, Side.LEFT)
    d = load_model_description().scaled(75.0, None, sub["segment_lengths_m"],
                                        sub["joint_locations_m"])
    fit = fit_patellar_track(gc5, Side.LEFT, d, NEUTRAL)
    assert fit is not None and fit.rms_m < 4e-3 and fit.max_m < 1e-2
    assert 0.6 < fit.flexion_ratio < 0.9
    described = with_osim_muscles(d, gc5, Side.LEFT, NEUTRAL)
    assert described.patella_flexion_ratio == fit.flexion_ratio
    lm = build_model(described, NEUTRAL)
    k = lm.muscle_names.index("vaslat")
    lengths = []
    for deg in (0.0, 60.0):
        q = lm.neutral_q().copy()
        th = np.deg2rad(deg)
        q[lm.tibiofemoral] = tibiofemoral_q(np.array([th, *NEUTRAL[1:]]))
        q[lm.patellofemoral] = lm.held_patella(np.array([th]))[0]
        lengths.append(muscle_lengths(lm, q)[k])
    assert 0.040 < lengths[1] - lengths[0] < 0.050
    path = shared_file("kneeloads/DM/DM.osim")
    sub_dm = subject_model_settings(path, Side.RIGHT)
    d_dm = load_model_description().scaled(70.0, None, sub_dm["segment_lengths_m"],
                                           sub_dm["joint_locations_m"])
    assert fit_patellar_track(read_osim(path), Side.RIGHT, d_dm, NEUTRAL) is None
