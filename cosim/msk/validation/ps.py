"""Validation of the rigid-knee model against the in-vivo eTibia forces of Grand Challenge PS.

The report (``docs/validation.md``, its figures and CSV files) is written by the orchestrator
layer, ``python -m orchestrator.validation_report --data-dir ../shared/data --out docs``; this
module only computes.

For each measured PS trial (ss1, ss3, ss8) the predicted tibiofemoral force (magnitude of the
joint reaction, like the eTibia's ``F_total_magnitude_N``; and the medial / lateral split) is
compared with the measurement over 0-100 % of the gait cycle, resampled to the trial's frames:
RMSE in body weights and Pearson's r, over all frames and over the frames whose ground reaction
is the limb's own (``GaitTrial.own_grf``: on ss3 the right forefoot stands on the left foot's
plate 1 from heel strike to 14 % of the cycle, :mod:`cosim.msk.trials.foot_contact`; a gait lab
would exclude those frames). Trials ss9 and ss11 have no published measurement: their
predictions are written to the report (peak values and a CSV). PS has no implant geometry, so
the split's compartment centres (the condyles' contact centres, z = -/+22.5 mm) and the neutral
pose come from the default parametric implant. The measured medial / lateral forces are the data
set's, derived by its authors from the instrumented tray's own load cells and geometry; nothing
here recomputes them. Every
configuration has PS's frontal alignment, measured on the static trial
(``PS/model/Static_for_scaling.trc``, :func:`cosim.msk.subject.alignment.static_alignment`; the
value is in docs/msk.md). The ground reaction is low-pass filtered at the kinematics' cut-off
(6 Hz, :class:`cosim.msk.dynamics.FilterSettings`; the cut-off PS's ExternalLoads files give),
so that joint moments at heel strike carry no filter mismatch (Kristianslund et al. 2012),
and the kinematics filter treats each record as the one gait cycle it is
(:data:`KINEMATICS_FILTER`, periodic edges: the reflected ones lose the accelerations of the
first and last frames, docs/msk.md "Filter edges").

Model configurations compared (:data:`CONFIGURATIONS`): the generic model scaled to body mass
and the reference height, and the model scaled to PS's own segment lengths and hip centre taken
from the subject's scaled OpenSim model (``PS/model/GC5.osim``), each with the sum of squared
activations (ideal and rigid-tendon Hill muscles) and with the volume-weighted criterion.

Cycle timing: the trials' gait percent is the loader's (:mod:`cosim.msk.trials.grand_challenge`):
the cycle runs from the first sample to the next heel strike or, where the files end before it, to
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
from cosim.msk.dynamics import FilterEdges, FilterSettings
from cosim.msk.knee_cycle import (
    MskSettings,
    SplitCentres,
    analyse_trial,
    axial_force_contributions,
    split_centres,
)
from cosim.msk.osim.muscles import subject_model_settings
from cosim.msk.osim.reader import read_osim
from cosim.msk.recruitment.optimisation import MuscleModel, Recruitment, StaticOptimisationSettings
from cosim.msk.subject.alignment import static_alignment
from cosim.msk.subject.osim_settings import subject_settings_from_osim
from cosim.msk.trials.grand_challenge import GrfFilter, load_grand_challenge_trial
from cosim.msk.trials.readers.etibia import read_etibia
from cosim.msk.trials.readers.trc import read_trc

__all__ = ["BLIND_TRIALS", "CONFIGURATIONS", "KINEMATICS_FILTER", "MEASURED_TRIALS", "PS_STATIC",
           "TrialScore",
           "calibrated_time_shift", "pearson_r", "rmse", "run_validation"]

log = logging.getLogger(__name__)

MEASURED_TRIALS = ("ss1", "ss3", "ss8")
BLIND_TRIALS = ("ss9", "ss11")
GC5_OSIM = Path("kneeloads/PS/model/GC5.osim")
#: PS's static trial: the frontal alignment of the instrumented leg (cosim.msk.subject.alignment)
PS_STATIC = Path("kneeloads/PS/model/Static_for_scaling.trc")

#: name -> (geometry: "generic" | "subject" | "osim", recruitment criterion, muscle model);
#: "subject": PS's segment lengths and hip centre from GC5.osim, generic muscles; "osim": the
#: same and GC5.osim's muscles (cosim.msk.osim.muscles)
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
    """One trial under one configuration (forces in body weights). ``rmse_own_bw``, ``r_own``:
    the total force over the frames whose ground reaction is the limb's own
    (``GaitTrial.own_grf``: the other foot not on the limb's plate); ``frames_own`` how many."""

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
    rmse_own_bw: float = np.nan
    r_own: float = np.nan
    frames_own: str = ""


#: each PS record is one gait cycle (first sample at the heel strike, last at about the next
#: one): the kinematics filter extends it periodically instead of reflecting its ends
KINEMATICS_FILTER = FilterSettings(edges=FilterEdges.PERIODIC)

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
                       filter=KINEMATICS_FILTER, **extra)


def run_validation(data_dir, configurations=tuple(CONFIGURATIONS),
                   centres: SplitCentres = SplitCentres.CONTACT):
    """Run every configuration on the PS trials, the split about the default parametric
    implant's ``centres`` (:func:`cosim.msk.knee_cycle.split_centres`).

    Returns
    -------
    (scores, results, measured, contributions, own) : :class:`TrialScore` list (measured
    trials); ``{(configuration, trial): MskResult}`` for all five trials;
    ``{trial: MeasuredKneeForce}`` resampled to the trial frames; ``{configuration: (gait %,
    axial_force_contributions)}`` at the predicted peak of the first measured trial;
    ``{trial: GaitTrial.own_grf}`` for all five trials.
    """
    root = find_data_dir(data_dir)
    if root is None or not (root / "kneeloads" / "PS").is_dir():
        raise InputError("the Grand Challenge PS data is not there (kneeloads/PS)",
                         str(data_dir))
    implant = build_implant(element_size=2e-3)
    centres = split_centres(implant, MskSettings(split_centres=centres))
    # the ground reaction low-passed like the kinematics (matched filtering; PS's
    # ExternalLoads files give the same 6 Hz for their load kinematics)
    grf = GrfFilter(FilterSettings().cutoff_Hz)
    trials = {t: load_grand_challenge_trial(root, "PS", t, grf_filter=grf) for t in
              MEASURED_TRIALS + BLIND_TRIALS}
    side = trials[MEASURED_TRIALS[0]].side
    alignment = {"knee_frontal_offset_m":
                 static_alignment(read_trc(root / PS_STATIC), side).knee_offset_m}
    geometry = {"generic": alignment,
                "subject": {**subject_settings_from_osim(read_osim(root / GC5_OSIM), side),
                            **alignment},
                "osim": {**subject_model_settings(root / GC5_OSIM, side), **alignment}}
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
                m, bw, own = measured[t], res.body_weight_N, trial.own_grf
                p = res.force_magnitude_N
                scores.append(TrialScore(t, conf, rmse(p, m.total_N) / bw, pearson_r(p, m.total_N),
                                         rmse(res.force_medial_N, m.medial_N) / bw,
                                         rmse(res.force_lateral_N, m.lateral_N) / bw,
                                         float(p.max() / bw), float(m.total_N.max() / bw),
                                         tuple(rmse(p[k], m.total_N[k]) / bw
                                               for k in _phases(trial.gait_percent)),
                                         float(np.abs(res.reserve_Nm).max()),
                                         f"{int(res.converged.sum())}/{len(res.converged)}",
                                         rmse(p[own], m.total_N[own]) / bw,
                                         pearson_r(p[own], m.total_N[own]),
                                         f"{int(own.sum())}/{len(own)}"))
    return scores, results, measured, contributions, {t: g.own_grf for t, g in trials.items()}


#: candidate delays of the prediction for :func:`calibrated_time_shift` [% of the cycle]
SHIFTS_PERCENT = tuple(np.arange(-4.0, 8.01, 0.5))


def calibrated_time_shift(results, measured, configuration: str,
                          calibration_trial: str = MEASURED_TRIALS[0]):
    """The delay of the predicted total force (in % of the cycle, the prediction resampled at
    ``g - shift``) that minimises its RMSE on ``calibration_trial`` only, and the RMSE [BW] and
    r of every measured trial with that delay: the eTibia cycle's time base is not documented,
    so this measures how much of the error is timing. Returns ``(shift, {trial: (rmse, r)})``.
    """
    def scored(trial: str, shift: float):
        res, m = results[(configuration, trial)], measured[trial]
        g = np.asarray(res.gait_percent)
        p = np.interp(g - shift, g, res.force_magnitude_N)
        return rmse(p, m.total_N) / res.body_weight_N, pearson_r(p, m.total_N)

    best = min(SHIFTS_PERCENT, key=lambda s: scored(calibration_trial, s)[0])
    return float(best), {t: scored(t, best) for t in MEASURED_TRIALS}

