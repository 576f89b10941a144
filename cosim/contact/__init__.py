"""Contact stage: elastic-foundation contact, the quasi-static pose solver and knee-simulator
drivers (ISO 14243-1 / -3 style, activities, musculoskeletal cycles). See docs/contact.md."""

from cosim.contact.drivers import (
    SOFT_TISSUE_SEED002,
    SOFT_TISSUE_SEED003,
    ActivityOptions,
    AxialLoadOptions,
    CsvOptions,
    ForceControlOptions,
    Iso14243_1Options,
    Iso14243_3Options,
    SoftTissue,
    SoftTissueModel,
    StanmoreRig,
    activity_loading,
    axial_load_line,
    contact_centres_z,
    iso14243_1_loading,
    iso14243_3_loading,
    loading_from_csv,
    loading_from_knee_cycle,
    read_waveforms_csv,
)
from cosim.contact.evaluate import ContactResult, evaluate_contact
from cosim.contact.law import foundation_pressure
from cosim.contact.patellofemoral import PatellofemoralResult, evaluate_patellofemoral
from cosim.contact.settings import ContactLaw, ContactSettings
from cosim.contact.solver import (
    FrameStatus,
    InsertContact,
    PoseSolution,
    Springs,
    solve_cycle,
    solve_pose,
)
from cosim.contact.waveforms import (
    Activity,
    Waveforms,
    activity_waveforms,
    iso14243_1_waveforms,
    iso14243_3_waveforms,
)

__all__ = [
    "SOFT_TISSUE_SEED002",
    "SOFT_TISSUE_SEED003",
    "Activity",
    "ActivityOptions",
    "AxialLoadOptions",
    "ContactLaw",
    "ContactResult",
    "ContactSettings",
    "CsvOptions",
    "ForceControlOptions",
    "FrameStatus",
    "InsertContact",
    "Iso14243_1Options",
    "Iso14243_3Options",
    "PatellofemoralResult",
    "PoseSolution",
    "SoftTissue",
    "SoftTissueModel",
    "Springs",
    "StanmoreRig",
    "Waveforms",
    "activity_loading",
    "activity_waveforms",
    "axial_load_line",
    "contact_centres_z",
    "evaluate_contact",
    "evaluate_patellofemoral",
    "foundation_pressure",
    "iso14243_1_loading",
    "iso14243_1_waveforms",
    "iso14243_3_loading",
    "iso14243_3_waveforms",
    "loading_from_csv",
    "loading_from_knee_cycle",
    "read_waveforms_csv",
    "solve_cycle",
    "solve_pose",
]
