"""orchestrator.layout: every field of every stage record goes writer -> results.h5 -> reader
unchanged (value, dtype, shape; mappings and optional fields included), every stored dataset
carries its unit, and a file without an optional field (written before it existed) reads back
with the field's default."""

import dataclasses

import h5py
import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.core.stage_data import ContactHistory, Damage, KneeCycle, KneeLoading
from cosim.implant import flat_slab
from orchestrator.layout import (
    CONTACT,
    CONTACT_CYCLE,
    LOADING,
    MSK,
    NODE_HISTORY,
    NOT_STORED,
    WEAR,
    epoch_path,
    field_kind,
    field_unit,
    nested,
    read_record,
)
from orchestrator.store import (
    EpochRecord,
    append_epoch,
    create_store,
    read_damage,
    read_epoch_group,
    read_knee_cycle,
    read_knee_loading,
)

RECORDS = (KneeCycle, KneeLoading, ContactHistory, Damage)
N_FRAMES = 7


def _transform(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = q * np.sign(np.linalg.det(q)), rng.normal(size=3) * 0.01
    return m


def _records(k: int, optional: bool, seed: int = 3):
    """One record of each class with random values in every field; ``optional``: the optional
    fields given (placements, compartment contact area), else left None."""
    rng = np.random.default_rng(seed)
    n = N_FRAMES
    t = np.linspace(0.0, 1.0, n)
    cycle = KneeCycle(t, rng.normal(size=(n, 6)), *rng.random((4, n)),
                      ligament_forces_N={"MCL": rng.random(n), "LCL": rng.random(n)},
                      residual=rng.random(n), converged=rng.random(n) > 0.3, source="test:msk",
                      muscle_forces_N={"soleus": rng.random(n)},
                      muscle_activations={"soleus": rng.random(n)})
    loading = KneeLoading(t, rng.normal(size=(n, 6)), rng.random(6) > 0.5,
                          rng.normal(size=(n, 6)), *rng.random((3, 6)), source="test",
                          tray_M_insert=_transform(rng) if optional else None,
                          carriage_M_femoral=_transform(rng) if optional else None)
    history = ContactHistory(t, np.stack([_transform(rng) for _ in range(n)]),
                             rng.random((n, k)), rng.normal(size=(n, k, 3)), *rng.random((5, n)),
                             rng.normal(size=(n, 2, 3)), friction_coefficient=0.07,
                             compartment_contact_area_m2=rng.random((n, 2)) if optional
                             else None)
    damage = Damage(5e5, *rng.random((5, k)), *rng.random(3))
    return cycle, loading, history, damage


def _store(tmp_path, optional: bool, node_history: bool = False):
    insert = flat_slab(0.02, 0.02, 0.006, 4e-3)
    cycle, loading, history, damage = _records(insert.n_nodes, optional)
    solved = dataclasses.replace(cycle, source="test:contact")
    k = insert.n_nodes
    record = EpochRecord(0, 0.0, 5e5, loading, cycle, solved, history, damage, np.ones(k),
                         np.zeros(k), 1e-9, 0.0, np.asarray(insert.vertices), True)
    path = tmp_path / "results.h5"
    create_store(path, "name: t\n", {"name": "t"}, insert)
    append_epoch(path, "coupled", record, node_history=node_history)
    return path, record


def _assert_field_equal(name, a, b):
    if isinstance(a, dict):
        assert sorted(a) == sorted(b), name
        for key in a:
            _assert_field_equal(f"{name}/{key}", a[key], b[key])
    elif isinstance(a, np.ndarray):
        b = np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=name)
    else:
        assert type(a) is type(b) or isinstance(a, float), name
        assert a == b, name


@pytest.mark.parametrize("optional", [True, False])
def test_every_record_field_round_trips(tmp_path, optional):
    path, rec = _store(tmp_path, optional)
    g = read_epoch_group(path, "coupled", 0)
    for read, written in ((read_knee_cycle(g[MSK]), rec.boundary_cycle),
                          (read_knee_cycle(nested(g, CONTACT_CYCLE)), rec.solved_cycle),
                          (read_knee_loading(g[LOADING]), rec.loading),
                          (read_damage(g[WEAR]), rec.damage)):
        for f in dataclasses.fields(written):
            a, b = getattr(written, f.name), getattr(read, f.name)
            if a is None:
                assert b is None, f.name
            else:
                _assert_field_equal(f"{type(written).__name__}.{f.name}", a, b)
    # the contact history: every stored field (its per-node histories only on request)
    contact = g[CONTACT]
    skipped = set(NOT_STORED[ContactHistory]) | set(NODE_HISTORY[ContactHistory])
    for f in dataclasses.fields(ContactHistory):
        value = getattr(rec.history, f.name)
        if f.name in skipped or value is None:
            assert f.name not in contact and f"@{f.name}" not in contact
        elif field_kind(ContactHistory, f.name) == "scalar":
            assert contact[f"@{f.name}"] == value
        else:
            _assert_field_equal(f.name, np.asarray(value), contact[f.name])


def test_node_history_stores_the_pressure_history(tmp_path):
    path, rec = _store(tmp_path, True, node_history=True)
    contact = read_epoch_group(path, "coupled", 0)[CONTACT]
    np.testing.assert_array_equal(contact["pressure_Pa"], rec.history.pressure_Pa)
    assert "slip_m" not in contact
    with pytest.raises(InputError, match="ContactHistory.slip_m is not stored"):
        read_record(ContactHistory, contact, "contact")


def test_every_record_field_has_a_unit_and_every_dataset_carries_it(tmp_path):
    for cls in RECORDS:
        for f in dataclasses.fields(cls):
            kind = field_kind(cls, f.name)
            if kind != "scalar" or f.type is float:
                assert field_unit(f.name) is not None, f"{cls.__name__}.{f.name} has no unit"
    path, _ = _store(tmp_path, True)
    with h5py.File(path, "r") as fh:
        datasets = []
        fh[epoch_path("coupled", 0)].visititems(
            lambda name, obj: datasets.append((name, obj)) if isinstance(obj, h5py.Dataset)
            else None)
        missing = [name for name, d in datasets if "unit" not in d.attrs]
    assert len(datasets) > 40 and not missing


def test_a_file_without_an_optional_field_reads_back_its_default(tmp_path):
    """A file written before an optional field existed (here: ``tray_M_insert`` and
    ``compartment_contact_area_m2`` deleted): the reader gives the record's default, None."""
    path, _ = _store(tmp_path, True)
    with h5py.File(path, "a") as fh:
        e = fh[epoch_path("coupled", 0)]
        del e[f"{CONTACT}/compartment_contact_area_m2"], e[f"{LOADING}/tray_M_insert"]
    g = read_epoch_group(path, "coupled", 0)
    loading = read_knee_loading(g[LOADING])
    assert loading.tray_M_insert is None and loading.carriage_M_femoral is not None
    assert "compartment_contact_area_m2" not in g[CONTACT]  # and the store still reads it:
    assert read_damage(g[WEAR]).cycles == 5e5
