"""Validation of the rigid-knee model against the in-vivo eTibia forces of Grand Challenge PS.

The report (``docs/validation.md``, its figures and CSV files) is written by the orchestrator
layer, ``python -m orchestrator.validation_report --data-dir ../shared/data --out docs``; this
module only computes.

For each measured PS trial (ss1, ss3, ss8) the predicted tibiofemoral force (magnitude of the
joint reaction, like the eTibia's ``F_total_magnitude_N``; and the medial / lateral split) is
compared with the measurement over 0-100 % of the gait cycle, resampled to the trial's frames:
RMSE in body weights and Pearson's r. Trials ss9 and ss11 have no published measurement: their
predictions are written to the report (peak values and a CSV). PS has no implant geometry, so
the compartment centres and the neutral pose come from the default parametric implant.

Model configurations compared (:data:`CONFIGURATIONS`): the generic model scaled to body mass
and the reference height, and the model scaled to PS's own segment lengths and hip centre taken
from the subject's scaled OpenSim model (``PS/model/GC5.osim``), each with the sum of squared
activations (ideal and rigid-tendon Hill muscles) and with the volume-weighted criterion.

Cycle timing: the trials' gait percent is the loader's (:mod:`cosim.msk.grand_challenge`): the
cycle runs from the first sample to the next heel strike or, where the files end before it, to
the last sample. This matches the eTibia cycle better than the estimated true cycle: with the
true percentages (truncated cycles not stretched) the ideal generic model's RMSE was 0.33 /
0.57 / 0.31 BW instead of 0.31 / 0.50 / 0.30 on ss1 / ss3 / ss8, and the toe-off lands at
61-65 % instead of the 64-66 % where the measured force drops (docs/msk.md).
"""

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.core.data_dir import find_data_dir
from cosim.core.errors import InputError
from cosim.implant.parametric import build_implant
from cosim.msk.grand_challenge import load_grand_challenge_trial
from cosim.msk.knee_cycle import (
    MskSettings,
    analyse_trial,
    axial_force_contributions,
    compartment_centroids,
)
from cosim.msk.optimisation import MuscleModel, Recruitment, StaticOptimisationSettings
from cosim.msk.osim import read_osim
from cosim.msk.osim_muscles import subject_model_settings
from cosim.msk.readers.etibia import read_etibia
from cosim.msk.subject import subject_settings_from_osim

__all__ = ["BLIND_TRIALS", "CONFIGURATIONS", "MEASURED_TRIALS", "TrialScore", "pearson_r", "rmse",
           "run_validation"]

log = logging.getLogger(__name__)

MEASURED_TRIALS = ("ss1", "ss3", "ss8")
BLIND_TRIALS = ("ss9", "ss11")
GC5_OSIM = Path("kneeloads/PS/model/GC5.osim")

#: name -> (geometry: "generic" | "subject" | "osim", recruitment criterion, muscle model);
#: "subject": PS's segment lengths and hip centre from GC5.osim, generic muscles; "osim": the
#: same and GC5.osim's muscles (cosim.msk.osim_muscles)
CONFIGURATIONS = {
    "generic": ("generic", Recruitment.ACTIVATION_SQUARED, MuscleModel.IDEAL),
    "generic-hill": ("generic", Recruitment.ACTIVATION_SQUARED, MuscleModel.RIGID_TENDON),
    "generic-volume": ("generic", Recruitment.VOLUME_WEIGHTED_SQUARED, MuscleModel.IDEAL),
    "subject": ("subject", Recruitment.ACTIVATION_SQUARED, MuscleModel.IDEAL),
    "subject-hill": ("subject", Recruitment.ACTIVATION_SQUARED, MuscleModel.RIGID_TENDON),
    "subject-volume": ("subject", Recruitment.VOLUME_WEIGHTED_SQUARED, MuscleModel.IDEAL),
    "osim": ("osim", Recruitment.ACTIVATION_SQUARED, MuscleModel.IDEAL),
    "osim-hill": ("osim", Recruitment.ACTIVATION_SQUARED, MuscleModel.RIGID_TENDON),
}


def rmse(a, b) -> float:
    """Root-mean-square difference of two equal-length series."""
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def pearson_r(a, b) -> float:
    """Pearson correlation coefficient of two series."""
    return float(np.corrcoef(np.asarray(a, float), np.asarray(b, float))[0, 1])


@dataclass(frozen=True)
class TrialScore:
    """One trial under one configuration (forces in body weights)."""

    trial: str
    configuration: str
    rmse_bw: float
    r: float
    rmse_medial_bw: float
    rmse_lateral_bw: float
    peak_predicted_bw: float
    peak_measured_bw: float
    rmse_phases_bw: tuple[float, float, float] = (np.nan, np.nan, np.nan)
    max_reserve_Nm: float = np.nan
    frames_converged: str = ""


#: gait-cycle phases of the per-phase RMSE: early stance, late stance, swing [%]
PHASES = ((0.0, 35.0), (35.0, 62.0), (62.0, 100.0))


def _phases(gait_percent):
    g = np.asarray(gait_percent)
    return [(g >= lo) & (g < hi if hi < 100 else g <= hi) for lo, hi in PHASES]


def _settings(configuration: str, geometry: dict) -> MskSettings:
    kind, criterion, muscle_model = CONFIGURATIONS[configuration]
    extra = geometry[kind]
    return MskSettings(optimisation=StaticOptimisationSettings(criterion,
                                                               muscle_model=muscle_model),
                       **extra)


def run_validation(data_dir, configurations=tuple(CONFIGURATIONS)):
    """Run every configuration on the PS trials.

    Returns
    -------
    (scores, results, measured, contributions) : :class:`TrialScore` list (measured trials);
    ``{(configuration, trial): MskResult}`` for all five trials; ``{trial: MeasuredKneeForce}``
    resampled to the trial frames; ``{configuration: (gait %, axial_force_contributions)}``
    at the predicted peak of the first measured trial.
    """
    root = find_data_dir(data_dir)
    if root is None or not (root / "kneeloads" / "PS").is_dir():
        raise InputError("the Grand Challenge PS data is not there (kneeloads/PS)",
                         str(data_dir))
    implant = build_implant(element_size=2e-3)
    centres = compartment_centroids(implant.insert)
    trials = {t: load_grand_challenge_trial(root, "PS", t) for t in
              MEASURED_TRIALS + BLIND_TRIALS}
    side = trials[MEASURED_TRIALS[0]].side
    geometry = {"generic": {}, "subject": subject_settings_from_osim(read_osim(root / GC5_OSIM),
                                                                     side),
                "osim": subject_model_settings(root / GC5_OSIM, side)}
    etibia = read_etibia(root)
    measured = {t: etibia[trials[t].name].resampled(trials[t].gait_percent)
                for t in MEASURED_TRIALS}
    scores, results = [], {}
    contributions = {}
    for conf in configurations:
        settings = _settings(conf, geometry)
        for t, trial in trials.items():
            res = analyse_trial(trial, implant.neutral_pose, centres, settings)
            results[(conf, t)] = res
            if t == MEASURED_TRIALS[0]:
                k = int(np.argmax(res.force_total_N))
                contributions[conf] = (float(res.gait_percent[k]), axial_force_contributions(
                    trial, implant.neutral_pose, res, k, settings))
            if t in measured:
                m, bw = measured[t], res.body_weight_N
                p = res.force_magnitude_N
                scores.append(TrialScore(t, conf, rmse(p, m.total_N) / bw, pearson_r(p, m.total_N),
                                         rmse(res.force_medial_N, m.medial_N) / bw,
                                         rmse(res.force_lateral_N, m.lateral_N) / bw,
                                         float(p.max() / bw), float(m.total_N.max() / bw),
                                         tuple(rmse(p[k], m.total_N[k]) / bw
                                               for k in _phases(trial.gait_percent)),
                                         float(np.abs(res.reserve_Nm).max()),
                                         f"{int(res.converged.sum())}/{len(res.converged)}"))
    return scores, results, measured, contributions
