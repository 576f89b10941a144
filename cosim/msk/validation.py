"""Validation of the rigid-knee model against the in-vivo eTibia forces of Grand Challenge PS.

Command (documented in ``docs/validation.md``)::

    python -m cosim.msk.validation --data-dir ../shared/data --out docs

For each measured PS trial (ss1, ss3, ss8) the predicted tibiofemoral force (magnitude of the
joint reaction, like the eTibia's ``F_total_magnitude_N``; and the medial / lateral split) is
compared with the measurement over 0-100 % of the gait cycle, resampled to the trial's frames:
RMSE in body weights and Pearson's r. Trials ss9 and ss11 have no published measurement: their
predictions are written to the report (peak values and a CSV). PS has no implant geometry, so
the compartment centres and the neutral pose come from the default parametric implant. Every
configuration has PS's frontal alignment, measured on the static trial
(``PS/model/Static_for_scaling.trc``, :func:`cosim.msk.alignment.static_alignment`; the value
is in docs/msk.md). The ground reaction is low-pass filtered at the kinematics' cut-off
(6 Hz, :class:`cosim.msk.dynamics.FilterSettings`; the cut-off PS's ExternalLoads files give),
so that joint moments at heel strike carry no filter mismatch (Kristianslund et al. 2012).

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

import argparse
import logging
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.core.data_dir import find_data_dir
from cosim.core.errors import InputError
from cosim.implant.parametric import build_implant
from cosim.msk.alignment import static_alignment
from cosim.msk.dynamics import FilterSettings
from cosim.msk.grand_challenge import GrfFilter, load_grand_challenge_trial
from cosim.msk.knee_cycle import (
    MskResult,
    MskSettings,
    analyse_trial,
    axial_force_contributions,
    compartment_centres,
)
from cosim.msk.optimisation import MuscleModel, Recruitment, StaticOptimisationSettings
from cosim.msk.osim import read_osim
from cosim.msk.osim_muscles import subject_model_settings
from cosim.msk.readers.etibia import read_etibia
from cosim.msk.readers.trc import read_trc
from cosim.msk.subject import subject_settings_from_osim

__all__ = ["CONFIGURATIONS", "TrialScore", "calibrated_time_shift", "main", "pearson_r", "rmse",
           "run_validation", "write_report"]

log = logging.getLogger(__name__)

MEASURED_TRIALS = ("ss1", "ss3", "ss8")
BLIND_TRIALS = ("ss9", "ss11")
GC5_OSIM = Path("kneeloads/PS/model/GC5.osim")
#: PS's static trial: the frontal alignment of the instrumented leg (cosim.msk.alignment)
PS_STATIC = Path("kneeloads/PS/model/Static_for_scaling.trc")
#: a regenerated report keeps everything from this line on (the FDK section)
FDK_MARKER = "<!-- fdk-validation -->"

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
    centres = compartment_centres(implant.insert)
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


def _figure(results, measured, configuration: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trials = MEASURED_TRIALS + BLIND_TRIALS
    fig, axes = plt.subplots(1, len(trials), figsize=(3.2 * len(trials), 3.2), sharey=True)
    for ax, t in zip(axes, trials, strict=True):
        res: MskResult = results[(configuration, t)]
        bw = res.body_weight_N
        ax.plot(res.gait_percent, res.force_magnitude_N / bw, "C0", label="predicted total")
        ax.plot(res.gait_percent, res.force_medial_N / bw, "C0--", lw=0.8, label="pred. medial")
        ax.plot(res.gait_percent, res.force_lateral_N / bw, "C0:", lw=0.8, label="pred. lateral")
        if t in measured:
            m = measured[t]
            ax.plot(m.gait_percent, m.total_N / bw, "k", label="eTibia total")
            ax.plot(m.gait_percent, m.medial_N / bw, "k--", lw=0.8, label="eTibia medial")
            ax.plot(m.gait_percent, m.lateral_N / bw, "k:", lw=0.8, label="eTibia lateral")
        ax.set_title(f"PS {t}" + ("" if t in measured else " (blind)"))
        ax.set_xlabel("gait cycle [%]")
    axes[0].set_ylabel("tibiofemoral force [BW]")
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(scores, results, measured, out_dir, command: str,
                 contributions: dict | None = None) -> Path:
    """Write ``validation.md``, ``figures/validation_ps.png`` and the blind-trial CSV."""
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    confs = list(dict.fromkeys(s.configuration for s in scores))
    for conf in confs:
        _figure(results, measured, conf, out / "figures" / f"validation_ps_{conf}.png")
    lines = [
        "# Validation: rigid-knee msk model vs eTibia (Grand Challenge PS)", "",
        "Generated by `" + command + "` (module `cosim.msk.validation`; see its docstring for",
        "the method). Predicted total = magnitude of the tibiofemoral joint reaction; medial /",
        "lateral from the moment balance about the compartment centres of the default",
        "parametric insert (PS has no implant geometry). Forces in body weights (BW, 75 kg).",
        "Aims (knee-loads issue): total RMSE <= 0.35 BW with r >= 0.9; medial and lateral",
        "RMSE <= 0.30 BW. Nothing in the models is calibrated against the measured force.",
        "All configurations have PS's frontal alignment from its static trial (the knee",
        "centre's offset from the hip-ankle line, `cosim.msk.alignment`, docs/msk.md) and",
        "the ground reaction filtered like the kinematics (6 Hz).",
        "Configurations: `generic` = generic model scaled to body mass, `subject` = scaled to",
        "PS's segment lengths and hip centre from GC5.osim, `osim` = the same with GC5.osim's",
        "own muscles (paths, wraps, parameters; `subject.model`); `-hill` = rigid-tendon Hill",
        "muscles, `-volume` = volume-weighted recruitment; otherwise ideal muscles, sum of",
        "squared activations. The FDK section at the end is written by",
        "`benchmarks/bench_fdk.py --validate` and kept as it is when this report is",
        "regenerated: its numbers are from the muscle set of its own run.", "",
        "| configuration | trial | RMSE total [BW] | Pearson r | RMSE medial [BW] | "
        "RMSE lateral [BW] | peak predicted [BW] | peak measured [BW] | "
        "RMSE 0-35 / 35-62 / 62-100 % [BW] | max reserve [N m] | frames converged |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in scores:
        ph = " / ".join(f"{v:.2f}" for v in s.rmse_phases_bw)
        lines.append(f"| {s.configuration} | {s.trial} | {s.rmse_bw:.2f} | {s.r:.2f} | "
                     f"{s.rmse_medial_bw:.2f} | {s.rmse_lateral_bw:.2f} | "
                     f"{s.peak_predicted_bw:.2f} | {s.peak_measured_bw:.2f} | {ph} | "
                     f"{s.max_reserve_Nm:.2f} | {s.frames_converged} |")
    lines += ["", "Mean over ss1, ss3, ss8:", "",
              "| configuration | RMSE total [BW] | Pearson r |", "|---|---|---|"]
    for conf in confs:
        sel = [s for s in scores if s.configuration == conf]
        lines.append(f"| {conf} | {np.mean([s.rmse_bw for s in sel]):.2f} | "
                     f"{np.mean([s.r for s in sel]):.2f} |")
    lines += ["", "Where the error is: per-phase RMSE (table above) and, at the predicted peak of "
              f"{MEASURED_TRIALS[0]}, the sources of the compressive force (the reaction is "
              "linear in the muscle tensions; 'external' = ground reaction, gravity and "
              "inertia; the six largest muscle contributions):", "",
              "| configuration | gait [%] | total [BW] | external [BW] | largest muscle "
              "contributions [BW] |", "|---|---|---|---|---|"]
    bw0 = results[(confs[0], MEASURED_TRIALS[0])].body_weight_N
    for conf, (pct, parts) in (contributions or {}).items():
        muscles = sorted(((k, v) for k, v in parts.items() if k != "external"),
                         key=lambda kv: -kv[1])[:6]
        total = sum(parts.values())
        lines.append(f"| {conf} | {pct:.0f} | {total / bw0:.2f} | {parts['external'] / bw0:.2f} "
                     "| " + ", ".join(f"{k} {v / bw0:.2f}" for k, v in muscles) + " |")
    lines += ["", "Model limits that bear on these numbers (docs/msk.md): rigid knee (secondary "
              "DOFs held), no ligaments, straight muscle lines except the iliopsoas over the "
              "pelvic brim, Hill muscles only in the `-hill` configurations and with derived "
              "tendon slack lengths, generic muscle geometry scaled per segment (not the "
              "subject model's paths), and a parametric insert in "
              "place of PS's unknown implant for the medial / lateral split.", ""]
    lines += ["## Blind predictions (no measurement published): ss9, ss11", "",
              "| configuration | trial | peak total [BW] | at gait [%] | peak medial [BW] | "
              "peak lateral [BW] |", "|---|---|---|---|---|---|"]
    for conf in confs:
        for t in BLIND_TRIALS:
            r = results[(conf, t)]
            bw, f = r.body_weight_N, r.force_magnitude_N
            k = int(np.argmax(f))
            lines.append(f"| {conf} | {t} | {f[k] / bw:.2f} | {r.gait_percent[k]:.0f} | "
                         f"{r.force_medial_N.max() / bw:.2f} | "
                         f"{r.force_lateral_N.max() / bw:.2f} |")
            table = np.column_stack([r.gait_percent, f, r.force_medial_N, r.force_lateral_N])
            np.savetxt(out / "figures" / f"validation_ps_{t}_{conf}.csv", table, delimiter=",",
                       header="gait_percent,total_N,medial_N,lateral_N", comments="",
                       fmt="%.6g")
    lines += ["", "## Figures", ""]
    for conf in confs:
        lines.append(f"![{conf}](figures/validation_ps_{conf}.png)")
        lines.append("")
    lines += ["Blind-trial curves: `figures/validation_ps_<trial>_<configuration>.csv` "
              "(N per frame).", ""]
    path = out / "validation.md"
    kept = ""
    if path.is_file():  # sections written by other tools (the FDK knee) follow this marker
        old = path.read_text()
        if FDK_MARKER in old:
            kept = old[old.index(FDK_MARKER):]
    path.write_text("\n".join(lines) + "\n" + (("\n" + kept) if kept else ""))
    return path


def main(argv=None) -> int:
    """CLI entry: ``python -m cosim.msk.validation --data-dir DIR --out DIR``."""
    parser = argparse.ArgumentParser(prog="python -m cosim.msk.validation",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", default=None,
                        help="reference data directory (default: $COSIM_DATA_DIR)")
    parser.add_argument("--out", default="docs", help="output folder (default: docs)")
    parser.add_argument("--configuration", action="append", choices=tuple(CONFIGURATIONS),
                        help="configuration(s) to run (default: all)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    try:
        scores, results, measured, contributions = run_validation(
            args.data_dir, tuple(args.configuration or CONFIGURATIONS))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for s in scores:
        print(f"{s.configuration:15s} {s.trial:5s} RMSE {s.rmse_bw:.2f} BW  r {s.r:.2f}  "
              f"peak {s.peak_predicted_bw:.2f} / {s.peak_measured_bw:.2f} BW")
    for conf in dict.fromkeys(s.configuration for s in scores):
        shift, shifted = calibrated_time_shift(results, measured, conf)
        print(f"{conf:15s} delay calibrated on {MEASURED_TRIALS[0]}: {shift:+.1f} %  " + "  ".join(
            f"{t} RMSE {e:.2f} BW r {r:.2f}" for t, (e, r) in shifted.items()))
    path = write_report(scores, results, measured, args.out,
                        "python -m cosim.msk.validation --data-dir <data> --out docs",
                        contributions)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
