"""The load sources of a study: a typed registry, options checked when the config is read.

Every ``load.source`` is one entry of :data:`LOAD_SOURCES`: the driver and the frozen dataclass
that declares its options. The simulator drivers of :mod:`cosim.contact.drivers` all have the
signature ``driver(implant, options) -> KneeLoading``; the musculoskeletal source is
:class:`MskLoads`, built from its options (``MskSettings`` from ``load.driver_options``,
``FdkSettings`` from ``load.fdk_options`` for the FDK knee), the gait trial and the contact stage.
:func:`load_options` turns the config's mappings into those options (by
:func:`orchestrator.options.options_from`, errors naming the config path); it runs when the
config is read (``parse_config``) and again when the stages are built. Where the config gives
a value outside ``driver_options`` (``load.n_frames``, ``load.activity``, ``load.csv_path``,
the component alignment of ``implant``), it fills the option of that name unless
``driver_options`` gives it (the alignment only from ``implant``).
"""

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from cosim import contact
from cosim.contact import (
    ActivityOptions,
    ContactSettings,
    CsvOptions,
    InsertContact,
    Iso14243_1Options,
    Iso14243_3Options,
    SoftTissueModel,
)
from cosim.core.errors import InputError
from cosim.core.stage_data import KneeCycle, KneeLoading
from cosim.implant.implant import Implant
from cosim.msk.fdk import FdkSettings, equilibrium_loading, fdk_trial
from cosim.msk.knee_cycle import MskSettings, knee_cycle
from cosim.msk.trials.trial import GaitTrial
from orchestrator.config import KneeModel, LoadSource, StudyConfig
from orchestrator.options import enum_member, options_from

__all__ = ["LOAD_SOURCES", "LoadSourceEntry", "LoadSourceFn", "MskLoads", "MskOptions",
           "PreviousPoses", "SimulatorDriver", "SimulatorLoads", "load_options"]


class LoadSourceFn(Protocol):
    """A bound load source: the boundary conditions of one cycle on the current implant, and
    the musculoskeletal KneeCycle behind them (None for simulator sources)."""

    def __call__(self, implant: Implant) -> tuple[KneeLoading, KneeCycle | None]: ...


class SimulatorDriver(Protocol):
    """A knee-simulator driver of :mod:`cosim.contact.drivers`."""

    def __call__(self, implant: Implant, options: Any) -> KneeLoading: ...


@dataclass(frozen=True)
class MskOptions:
    """Options of the musculoskeletal source: the model's settings, for the FDK knee the FDK
    solver's (None: the rigid knee), and the rigid knee's contact hand-off restraint
    (``load.driver_options.soft_tissue``: AP and IE solved against its springs instead of
    prescribed, :func:`cosim.contact.loading_from_knee_cycle`)."""

    msk: MskSettings
    fdk: FdkSettings | None
    soft_tissue: SoftTissueModel = SoftTissueModel.NONE


@dataclass(frozen=True)
class LoadSourceEntry:
    """A load source: its driver and the type of its options (``options_type`` is what
    ``load.driver_options`` becomes)."""

    driver: SimulatorDriver | type["MskLoads"]
    options_type: type


@dataclass(frozen=True)
class SimulatorLoads:
    """A simulator driver bound to its options."""

    driver: SimulatorDriver
    options: Any

    def __call__(self, implant: Implant) -> tuple[KneeLoading, None]:
        return self.driver(implant, self.options), None


class PreviousPoses:
    """Workspace of one study's FDK source: the states of its last solve (the poses (n, 6);
    with a free patella (n, 11), the poses and ``patella_xi``) and its carried Newton matrices
    (``FdkResult.carried_jacobian``), or None."""

    def __init__(self):
        self.pose = None
        self.jacobian = None


@dataclass(frozen=True, eq=False)
class MskLoads:
    """The musculoskeletal source: the model on the current insert; with the FDK knee the
    contact stage's ``InsertContact`` of that insert, and its equilibrium is the contact
    stage's input (evaluated, not solved again). Each FDK solve after the first starts from
    the previous one's states (``fdk_trial(start_pose=...)``: the frame-to-frame motion as it
    was on the less worn insert, with a free patella its coordinates too; docs/fdk.md) and its
    first frame's Newton matrix (``start_jacobian``: no differenced Jacobian after the first
    epoch); a resumed run's first
    coupled epoch starts frame to frame, so it agrees with an uninterrupted run within the FDK
    tolerances."""

    options: MskOptions
    trial: GaitTrial
    contact_settings: ContactSettings
    patellofemoral: Callable | None = None
    previous: PreviousPoses = dataclasses.field(default_factory=PreviousPoses, repr=False)

    def __call__(self, implant: Implant) -> tuple[KneeLoading, KneeCycle]:
        if self.options.fdk is None:
            cycle = knee_cycle(self.trial, implant, self.options.msk)
            return contact.loading_from_knee_cycle(
                cycle, implant, soft_tissue=self.options.soft_tissue), cycle
        knee_contact = InsertContact(implant, self.contact_settings)
        result = fdk_trial(self.trial, implant, knee_contact, self.options.fdk, self.options.msk,
                           patellofemoral=self.patellofemoral, start_pose=self.previous.pose,
                           start_jacobian=self.previous.jacobian)
        # the next solve's start: the states, with a free patella its coordinates too
        self.previous.pose = (np.c_[result.pose, result.patella_xi] if result.patella_free
                              else result.pose)
        self.previous.jacobian = result.carried_jacobian
        return equilibrium_loading(result), result.knee_cycle()


LOAD_SOURCES: dict[LoadSource, LoadSourceEntry] = {
    LoadSource.ISO14243_1: LoadSourceEntry(contact.iso14243_1_loading, Iso14243_1Options),
    LoadSource.ISO14243_3: LoadSourceEntry(contact.iso14243_3_loading, Iso14243_3Options),
    LoadSource.ACTIVITY: LoadSourceEntry(contact.activity_loading, ActivityOptions),
    LoadSource.CSV: LoadSourceEntry(contact.loading_from_csv, CsvOptions),
    LoadSource.MSK: LoadSourceEntry(MskLoads, MskSettings),
}
"""``load.source`` -> its driver and options type."""

_ALIGNMENT = ("femoral_alignment", "insert_alignment")


def load_options(config: StudyConfig, subject_model: dict | None = None):
    """The typed options of the study's load source (``LOAD_SOURCES[source].options_type``;
    :class:`MskOptions` for ``msk``).

    ``subject_model``: ``MskSettings`` values of the subject's OpenSim model (msk), under the
    ones ``driver_options`` gives.

    Raises
    ------
    InputError : ``source`` the config path of the bad value.
    """
    c = config.load
    given = dict(c.driver_options)
    for name in _ALIGNMENT:
        if name in given:
            raise InputError(f"give the component alignment as implant.{name}",
                             f"load.driver_options.{name}")
    femoral, insert = config.implant.alignment_vectors()
    alignment = {"femoral_alignment": femoral, "insert_alignment": insert}
    options_type = LOAD_SOURCES[c.source].options_type
    if c.source is LoadSource.MSK:
        restraint = SoftTissueModel.NONE
        if "soft_tissue" in given:  # the contact hand-off's option, not the model's
            path = "load.driver_options.soft_tissue"
            restraint = enum_member(SoftTissueModel, given.pop("soft_tissue"), path)
            if restraint is not SoftTissueModel.NONE and c.knee is KneeModel.FDK:
                raise InputError("the FDK knee balances its own ligaments; a soft-tissue "
                                 "restraint applies to the rigid knee", path)
        msk = options_from(options_type, {**(subject_model or {}), **given},
                           "load.driver_options", supplied=_ALIGNMENT)
        fdk = (options_from(FdkSettings, c.fdk_options, "load.fdk_options")
               if c.knee is KneeModel.FDK else None)
        return MskOptions(dataclasses.replace(msk, **alignment), fdk, restraint)
    names = {f.name for f in dataclasses.fields(options_type)}
    if any(any(v) for v in alignment.values()) and not set(_ALIGNMENT) <= names:
        raise InputError(f"load source {c.source.value!r} does not take a component "
                         "alignment (force-controlled simulator drivers and msk do)",
                         "implant.femoral_alignment / insert_alignment")
    context = {"n_frames": c.n_frames, "path": c.csv_path, "activity": c.activity}
    context = {k: v for k, v in context.items() if k in names and k not in given}
    options = options_from(options_type, {**context, **given}, "load.driver_options",
                           supplied=_ALIGNMENT)
    if set(_ALIGNMENT) <= names:
        options = dataclasses.replace(options, **alignment)
    return options
