"""Benchmark and wear-sensitivity study of the FDK knee (cosim.msk.fdk).

    python benchmarks/bench_fdk.py                 # one FDK cycle, held and free patella
    python benchmarks/bench_fdk.py --scar          # + intact vs 0.3 mm medial scar, per mode
    python benchmarks/bench_fdk.py --validate DATA # PS ss1/ss3/ss8 vs eTibia, ss9/ss11
                                   [--scheme joint] # ... with the joint scheme
                                   [--keep-pcl]    # ... with the PCL (a CR knee)
                                   [--straight-leg] # ... without PS's static frontal
                                                   # alignment, ground reaction at 15 Hz
                                   [--figures DIR] # where the blind-trial CSVs go (docs/figures)
    python benchmarks/bench_fdk.py --compare-old   # + each cycle with the previous solver (LM on
                                                   # |r|^2, a fresh Jacobian per step: analytic
                                                   # since session 9, differenced before)
    python benchmarks/bench_fdk.py --baseline REV  # + each cycle with the library of the git
                                                   # revision REV (e.g. the session's start),
                                                   # run first, in a subprocess, same machine
                                   [--tolerance-scale 0.1] # both at 0.1 x the tolerances (the
                                                   # issue's agreement check)
    python benchmarks/bench_fdk.py --worn          # + the 0.3 mm medial scar solved frame to
                                                   # frame and from the intact cycle's poses
                                                   # (a coupled epoch's warm start)
    python benchmarks/bench_fdk.py --scheme both   # each cycle with the alternation and the
                                                   # joint scheme (FdkSettings.scheme), their
                                                   # agreement, and each one's next epoch
                                                   # (scarred insert, from the cycle's poses
                                                   # and carried Jacobian)
    options: --frames 101 --element-size 2e-3 --design cr_conforming
             --patella free|held|both (default both for the cycle and --scar; --validate
             uses the one given, default held)

Prints wall times and ratios (not a timed test). The contact model is
``cosim.contact.InsertContact`` of the implant (analytic contact stiffness), as the orchestrator
passes it; the free patella gets ``cosim.contact.evaluate_patellofemoral`` bound to the default
button and the groove fitted to the model's held track (:func:`cosim.msk.fdk.patellar_geometry`).
"""

import argparse
import contextlib
import functools
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cosim.contact import ContactSettings, InsertContact, evaluate_patellofemoral
from cosim.implant import DESIGNS
from cosim.implant.parametric import build_implant
from cosim.msk.fdk import FdkSettings, fdk_trial, patellar_geometry
from cosim.msk.knee_cycle import MskSettings, compartment_centroids, knee_cycle
from cosim.msk.trials.generic_gait import generic_gait
from cosim.wear.synthetic import scarred_insert


def scarred(implant):
    """The implant with the 0.3 mm smooth medial wear scar (12 mm radius) of the sensitivity
    study (:func:`cosim.wear.synthetic.scarred_insert` on the medial compartment centre)."""
    ins = implant.insert
    return implant.with_insert(scarred_insert(ins, compartment_centroids(ins)[0]))


def patellofemoral_contact():
    """The patellofemoral contact as a caller binds it for the FDK knee."""
    button, trochlea = patellar_geometry()
    return functools.partial(evaluate_patellofemoral, button, trochlea,
                             settings=ContactSettings())


@contextlib.contextmanager
def _counted(owner, name, counter, index):
    """Within the block, ``counter[index]`` counts the calls of ``owner.name``."""
    inner = getattr(owner, name)

    def counted(*args, **kwargs):
        counter[index] += 1
        return inner(*args, **kwargs)

    setattr(owner, name, counted)
    try:
        yield
    finally:
        setattr(owner, name, inner)


@contextlib.contextmanager
def counted_states(counter):
    """Within the block, ``counter[0]`` counts the FDK knee's state evaluations (its
    ``_passive_loads``: kinematics, muscle paths, ligaments and contacts at one state) and
    ``counter[1]`` its differenced Jacobians (``FdkKnee.differenced_jacobian``; an older
    revision's ``solver._fd_jacobian``): a benchmark's look inside, which works on an older
    revision's library too. (The analytic Jacobians formed are the result's
    ``solver_counts``: :func:`run`.)"""
    from cosim.msk.fdk import solver
    from cosim.msk.fdk.residual import FdkKnee

    fd = (FdkKnee, "differenced_jacobian") if hasattr(FdkKnee, "differenced_jacobian") \
        else (solver, "_fd_jacobian")
    with _counted(FdkKnee, "_passive_loads", counter, 0), _counted(*fd, counter, 1):
        yield


def run(implant, trial, settings, free_patella=False, msk_settings=None, start_pose=None,
        start_jacobian=None):
    """One FDK cycle: (result, wall time [s], (state evaluations, differenced Jacobians,
    analytic Jacobians))."""
    contact = InsertContact(implant, ContactSettings())
    pf = patellofemoral_contact() if free_patella else None
    t, cpu = time.perf_counter(), time.process_time()
    counts = [0, 0, 0]
    warm = {} if start_jacobian is None else {"start_jacobian": start_jacobian}
    with counted_states(counts):
        res = fdk_trial(trial, implant, contact, settings, msk_settings, patellofemoral=pf,
                        start_pose=start_pose, **warm)
    # the analytic Jacobians formed (FdkKnee.fresh_jacobian; none before session 9's)
    counts[2] = getattr(res, "solver_counts", {}).get("analytic_jacobians", 0)
    wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    print(f"  ({trial.name}: wall {wall:.1f} s, process CPU {cpu:.1f} s, {counts[0]} state "
          f"evaluations, {counts[1]} differenced and {counts[2]} analytic Jacobians; the "
          f"CPU time is the steadier measure on a shared machine)")
    return res, wall, tuple(counts)


def summary(res, bw):
    g = res.gait_percent
    i20 = int(np.argmin(np.abs(g - 20.0)))
    stance = g <= 60.0
    mcl = [k for k, n in enumerate(res.ligament_names) if n.startswith("MCL")]
    mcl_force = res.ligament_force_N[:, mcl].sum(1)
    return {
        "medial_20pct_BW": res.force_medial_N[i20] / bw,
        "lateral_20pct_BW": res.force_lateral_N[i20] / bw,
        "lateral_share_stance": res.force_lateral_N[stance].sum() / res.force_total_N[stance].sum(),
        "MCL_peak_N": mcl_force.max(),
        "MCL_20pct_N": mcl_force[i20],
        "AP_range_mm": np.ptp(res.pose[:, 3]) * 1e3,
        "IE_range_deg": np.degrees(np.ptp(res.pose[:, 2])),
        "converged": f"{int(res.converged.sum())}/{len(res.converged)}",
    }


def validate(data_dir, element_size, keep_pcl=False, free_patella=False, figures=None,
             straight_leg=False, scheme=None):
    """FDK on Grand Challenge PS (the default parametric insert, as in the rigid-knee
    validation; PCL resected unless ``keep_pcl``: seed 000 models this subject's implant as
    cruciate-retaining with a PCL): RMSE [BW] and r of the medial, lateral and total contact
    force against the eTibia for ss1, ss3, ss8; peaks of ss9 / ss11, whose curves go to
    ``figures/validation_ps_<trial>_fdk.csv`` (``_fdk-free`` with the free patella; columns
    ``gait_percent,total_N,medial_N,lateral_N``, the format of the rigid knee's
    ``cosim.msk.validation.ps`` report) when ``figures`` is given. The conditions are the rigid
    knee report's: PS's frontal alignment from its static trial
    (``MskSettings.knee_frontal_offset_m``,
    :func:`cosim.msk.subject.alignment.static_alignment`) and
    the ground reaction filtered like the kinematics (6 Hz), the kinematics filtered with
    periodic edges (:data:`cosim.msk.validation.ps.KINEMATICS_FILTER`); ``straight_leg``: the
    models' straight leg, the loader's default 15 Hz and reflected edges, as this benchmark ran
    before."""
    from cosim.core.data_dir import find_data_dir
    from cosim.msk.dynamics import FilterSettings
    from cosim.msk.subject.alignment import static_alignment
    from cosim.msk.trials.grand_challenge import GrfFilter, load_grand_challenge_trial
    from cosim.msk.trials.readers.etibia import read_etibia
    from cosim.msk.trials.readers.trc import read_trc
    from cosim.msk.validation.ps import KINEMATICS_FILTER, PS_STATIC, pearson_r, rmse

    root = find_data_dir(data_dir)
    etibia = read_etibia(root)
    grf = GrfFilter() if straight_leg else GrfFilter(FilterSettings().cutoff_Hz)
    msk = None
    settings = FdkSettings() if keep_pcl else FdkSettings(excluded_ligaments=("PCL",))
    if scheme is not None:  # (default: FdkSettings's)
        settings = replace(settings, scheme=scheme)
    print(f"{'trial':<6}{'RMSE m':>8}{'r m':>6}{'RMSE l':>8}{'r l':>6}{'RMSE t':>8}{'r t':>6}"
          f"{'peak t':>8}{'conv':>9}{'time s':>8}{'handed':>8}{'unset':>7}")
    for name in ("ss1", "ss3", "ss8", "ss9", "ss11"):
        trial = load_grand_challenge_trial(root, "PS", name, grf_filter=grf)
        if msk is None:
            offset = 0.0 if straight_leg else \
                static_alignment(read_trc(root / PS_STATIC), trial.side).knee_offset_m
            msk = MskSettings() if straight_leg else \
                MskSettings(knee_frontal_offset_m=offset, filter=KINEMATICS_FILTER)
            print(f"knee frontal offset {offset * 1e3:.1f} mm, ground reaction cut-off "
                  f"{grf.cutoff_Hz} Hz")
        implant = build_implant(element_size=element_size, side=trial.side)
        res, t, _ = run(implant, trial, settings, free_patella, msk)
        bw = trial.body_weight_N
        conv = f"{int(res.converged.sum())}/{len(res.converged)}"
        counts = f"{res.solver_counts['handovers']:8d}{res.solver_counts['unsettled']:7d}"
        if trial.name in etibia:
            m = etibia[trial.name].resampled(trial.gait_percent)
            row = [rmse(res.force_medial_N, m.medial_N) / bw,
                   pearson_r(res.force_medial_N, m.medial_N),
                   rmse(res.force_lateral_N, m.lateral_N) / bw,
                   pearson_r(res.force_lateral_N, m.lateral_N),
                   rmse(res.force_total_N, m.total_N) / bw,
                   pearson_r(res.force_total_N, m.total_N)]
            print(f"{name:<6}" + "".join(f"{v:8.2f}" if k % 2 == 0 else f"{v:6.2f}"
                                         for k, v in enumerate(row))
                  + f"{res.force_total_N.max() / bw:8.2f}{conv:>9}{t:8.1f}{counts}")
        else:
            print(f"{name:<6}{'(no measurement)':>42}{res.force_total_N.max() / bw:8.2f}"
                  f"{conv:>9}{t:8.1f}{counts}  peak medial {res.force_medial_N.max() / bw:.2f}, "
                  f"lateral {res.force_lateral_N.max() / bw:.2f} BW")
            if figures is not None:
                conf = "fdk-free" if free_patella else "fdk"
                path = Path(figures) / f"validation_ps_{name}_{conf}.csv"
                table = np.column_stack([res.gait_percent, res.force_total_N,
                                         res.force_medial_N, res.force_lateral_N])
                np.savetxt(path, table, delimiter=",", comments="", fmt="%.6g",
                           header="gait_percent,total_N,medial_N,lateral_N")
                print(f"      wrote {path} ({int((~res.converged).sum())} frames not "
                      f"converged: {np.flatnonzero(~res.converged).tolist()})")


def save(res, counts, path):
    """The cycle's poses, forces, convergence, iterations, state evaluations and CPU time to an
    ``.npz`` (what a ``--baseline`` subprocess hands back)."""
    np.savez(path, pose=res.pose, force_total_N=res.force_total_N,
             muscle_force_N=res.muscle_force_N,
             force_medial_N=res.force_medial_N, force_lateral_N=res.force_lateral_N,
             converged=res.converged, iterations=res.iterations, cpu_s=res.timing_s["cpu"],
             states=counts[0], differenced=counts[1], analytic=counts[2])


def baseline(rev, free, args, folder):
    """The same cycle with the library of git revision ``rev`` (exported to ``folder``, this
    script run there in a subprocess): its saved results (:func:`save`)."""
    src = Path(folder) / "src"
    if not src.exists():
        src.mkdir()
        root = Path(__file__).resolve().parents[1]
        archive = subprocess.run(["git", "-C", str(root), "archive", rev], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    out = Path(folder) / f"{'free' if free else 'held'}.npz"
    cmd = [sys.executable, str(Path(__file__).resolve()), "--save", str(out),
           "--patella", "free" if free else "held", "--frames", str(args.frames),
           "--element-size", str(args.element_size), "--design", args.design,
           "--tolerance-scale", str(args.tolerance_scale)]
    subprocess.run(cmd, check=True, cwd=src, env=dict(os.environ, PYTHONPATH=str(src)))
    return dict(np.load(out))


def compare(ref, res, label):
    """Pose, total-force and muscle-force differences on the frames converged in both."""
    ok = ref["converged"] & res.converged
    d = np.abs(ref["pose"] - res.pose)[ok]
    rel = np.abs(ref["force_total_N"] - res.force_total_N)[ok] \
        / np.maximum(res.force_total_N[ok], 1.0)
    muscles = ""
    if "muscle_force_N" in ref:
        dm = np.abs(ref["muscle_force_N"] - res.muscle_force_N)[ok]
        muscles = (f", muscle force {dm.max():.2f} N (largest tension "
                   f"{res.muscle_force_N.max():.0f} N)")
    print(f"  {label}, {int(ok.sum())} frames converged in both: pose "
          f"{np.degrees(d[:, :3]).max():.3f} deg / {d[:, 3:].max() * 1e3:.3f} mm, "
          f"total force {rel.max():.2%}{muscles}")


def report(res, t_fdk, label, t_rigid, free):
    """Print one cycle's time, its parts and convergence."""
    tm = res.timing_s
    aim = 10.0 if free else 5.0  # issue #15's aims for the 101-frame cycle [s]
    print(f"FDK cycle, {label}  {t_fdk:7.2f} s  "
          f"(ratio to the {aim:.0f} s aim: {t_fdk / aim:.1f}; to the rigid knee: "
          f"{t_fdk / t_rigid:.1f})")
    for key in ("contact", "contact_pf", "ligaments", "recruitment", "dynamics"):
        print(f"  {key:<12} {tm[key]:7.2f} s  {tm[key] / tm['total']:6.1%}")
    print(f"  frames converged {int(res.converged.sum())}/{len(res.converged)}, "
          f"LM iterations mean {res.iterations.mean():.1f}, max {res.iterations.max()}, "
          f"max regularisation share {res.regularisation_share.max():.4f}; solve CPU "
          f"{tm['cpu']:.2f} s")
    counts = getattr(res, "solver_counts", {})
    print(f"  joint frames handed over {counts.get('handovers', 0)}, accepted on the residual "
          f"with the pose unsettled {counts.get('unsettled', 0)}")
    if free:
        pfl = -np.degrees(res.patella_q[:, 3])
        flex = np.degrees(res.pose[:, 0])
        k = np.argmax(flex)
        print(f"  patellofemoral force peak {res.patellofemoral_force_N.max():.0f} N, "
              f"tendon peak {np.nanmax(res.patellar_tendon_N):.0f} N; at peak flexion "
              f"{flex[k]:.0f} deg: patellar flexion {pfl[k]:.1f} deg "
              f"(ratio {pfl[k] / flex[k]:.2f}), tilt "
              f"{np.degrees(res.patella_q[k, 4]):.1f}, rotation "
              f"{np.degrees(res.patella_q[k, 5]):.1f} deg, shift "
              f"{res.patella_q[k, 2] * 1e3:.1f} mm; max |patella residual| "
              f"{np.abs(res.patella_residual).max():.3f} N m")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=101)
    ap.add_argument("--element-size", type=float, default=2e-3)
    ap.add_argument("--design", default="cr_conforming")
    ap.add_argument("--scar", action="store_true")
    ap.add_argument("--validate", metavar="DATA_DIR")
    ap.add_argument("--keep-pcl", action="store_true", help="validation with the PCL")
    ap.add_argument("--straight-leg", action="store_true",
                    help="validation without PS's static alignment, ground reaction at 15 Hz")
    ap.add_argument("--patella", choices=("free", "held", "both"), default=None)
    ap.add_argument("--figures", help="folder for the blind-trial CSVs of --validate")
    ap.add_argument("--worn", action="store_true",
                    help="also solve the scarred insert frame to frame and from the intact "
                         "cycle's poses (fdk_trial start_pose, as a coupled epoch starts)")
    ap.add_argument("--compare-old", action="store_true",
                    help="also run each cycle with the previous solver (energy_merit=False, "
                         "secant_jacobian=False)")
    ap.add_argument("--baseline", metavar="REV",
                    help="also run each cycle, first, with the library of this git revision")
    ap.add_argument("--tolerance-scale", type=float, default=1.0,
                    help="FDK residual and pose tolerances times this (default 1: 1 N, "
                         "0.05 N m, 1e-6 m, 0.01 deg)")
    ap.add_argument("--scheme", choices=("alternation", "joint", "both"),
                    help="the FDK scheme(s) of the cycles (default FdkSettings.scheme's)")
    ap.add_argument("--save", help=argparse.SUPPRESS)  # a --baseline subprocess's results
    args = ap.parse_args()
    if args.validate:
        if args.scheme == "both":
            ap.error("--validate takes one --scheme")
        validate(args.validate, args.element_size, args.keep_pcl, args.patella == "free",
                 args.figures, args.straight_leg, args.scheme)
        return
    implant = build_implant(DESIGNS[args.design], element_size=args.element_size)
    trial = generic_gait(n_frames=args.frames)
    base = FdkSettings()
    scale = args.tolerance_scale
    settings = FdkSettings(force_tolerance_N=base.force_tolerance_N * scale,
                           moment_tolerance_Nm=base.moment_tolerance_Nm * scale)
    if hasattr(base, "pose_tolerance_m"):  # (an older revision's FdkSettings has none)
        settings = replace(settings, pose_tolerance_m=base.pose_tolerance_m * scale,
                           pose_tolerance_rad=base.pose_tolerance_rad * scale)
    if args.save:
        free = args.patella == "free"
        res, t_fdk, states = run(implant, trial, settings, free)
        report(res, t_fdk, f"{args.patella} patella, baseline revision", np.nan, free)
        save(res, states, args.save)
        return
    print(f"design {args.design}, {len(implant.insert.articular_nodes)} articular nodes, "
          f"{args.frames} frames, tolerances {settings.force_tolerance_N:g} N / "
          f"{settings.moment_tolerance_Nm:g} N m")
    t = time.perf_counter()
    knee_cycle(trial, implant)
    t_rigid = time.perf_counter() - t
    print(f"rigid knee cycle            {t_rigid:7.2f} s")
    modes = {"free": (True,), "held": (False,), "both": (False, True)}[args.patella or "both"]
    results = {}
    schemes = ("alternation", "joint") if args.scheme == "both" \
        else (args.scheme or settings.scheme.value,)
    variants = [(f"{sch} scheme", replace(settings, scheme=sch)) for sch in schemes]
    if args.compare_old:
        variants.append(("old: LM, a fresh Jacobian per step",
                         replace(settings, energy_merit=False, secant_jacobian=False)))
    folder = tempfile.TemporaryDirectory() if args.baseline else None
    for free in modes:
        ref = None
        if args.baseline:
            print(f"baseline {args.baseline}, {'free' if free else 'held'} patella:")
            ref = baseline(args.baseline, free, args, folder.name)
        for label, variant in variants:
            res, t_fdk, states = run(implant, trial, variant, free)
            report(res, t_fdk, f"{'free' if free else 'held'} patella, {label}", t_rigid, free)
            if args.scheme == "both":
                worn = scarred(implant)
                print(f"  next epoch ({label}: scarred insert, from this cycle's poses and "
                      "carried Jacobian):")
                # the states a study's load source carries: with a free patella its xi too
                warm = np.c_[res.pose, res.patella_xi] if free else res.pose
                nxt = run(worn, trial, variant, free, start_pose=warm,
                          start_jacobian=res.carried_jacobian)[0]
                print(f"    solve CPU {nxt.timing_s['cpu']:.2f} s, converged "
                      f"{int(nxt.converged.sum())}/{len(nxt.converged)}, iterations "
                      f"{nxt.iterations.sum()}, counts {nxt.solver_counts}")
            if ref is not None and not label.startswith("old"):
                print(f"  baseline {args.baseline}: solve CPU {float(ref['cpu_s']):.2f} s, "
                      f"{int(ref['converged'].sum())}/{len(ref['converged'])} converged, "
                      f"iterations mean {ref['iterations'].mean():.1f}, "
                      f"{int(ref['states'])} state evaluations, "
                      f"{int(ref.get('differenced', -1))} differenced / "
                      f"{int(ref.get('analytic', 0))} analytic Jacobians; new: "
                      f"{states[0]}, {states[1]} / {states[2]}; "
                      f"new / baseline CPU {res.timing_s['cpu'] / float(ref['cpu_s']):.2f}")
                compare(ref, res, f"new vs {args.baseline}")
            if free not in results:
                results[free] = res
                continue
            new = results[free]
            compare({"converged": new.converged, "pose": new.pose,
                     "force_total_N": new.force_total_N, "muscle_force_N": new.muscle_force_N},
                    res, f"{label} vs {variants[0][0]}")
    if len(results) == 2:
        a, b = results[False], results[True]
        bw = trial.body_weight_N
        def rms(x, y):
            return np.sqrt(np.mean((x - y) ** 2)) / bw

        print(f"free - held patella: medial force RMS "
              f"{rms(b.force_medial_N, a.force_medial_N):.3f} BW, lateral "
              f"{rms(b.force_lateral_N, a.force_lateral_N):.3f} BW, total "
              f"{rms(b.force_total_N, a.force_total_N):.3f} BW, AP max "
              f"{np.abs(b.pose[:, 3] - a.pose[:, 3]).max() * 1e3:.2f} mm")
    if args.worn:
        for free in modes:
            worn = scarred(implant)
            cold = run(worn, trial, settings, free)[0]
            prev = results[free]
            warm = run(worn, trial, settings, free,
                       start_pose=np.c_[prev.pose, prev.patella_xi] if free else prev.pose)[0]
            for label, r in (("frame to frame", cold), ("from the intact poses", warm)):
                print(f"worn insert, {'free' if free else 'held'} patella, {label}: process "
                      f"CPU {r.timing_s['cpu']:.1f} s, iterations {r.iterations.sum()} (max "
                      f"{r.iterations.max()}), converged {int(r.converged.sum())}/"
                      f"{len(r.converged)}")
            ok = cold.converged & warm.converged
            d = np.abs(cold.pose - warm.pose)[ok]
            print(f"  the two starts' solutions: pose {np.degrees(d[:, :3]).max():.3f} deg / "
                  f"{d[:, 3:].max() * 1e3:.3f} mm apart")
    if not args.scar:
        return
    bw = trial.body_weight_N
    for free in modes:
        print(f"0.3 mm medial scar, {'free' if free else 'held'} patella")
        worn = run(scarred(implant), trial, settings, free)[0]
        a, b = summary(results[free], bw), summary(worn, bw)
        print(f"{'quantity':<24}{'intact':>12}{'0.3 mm medial scar':>20}{'change':>10}")
        for key in a:
            if key == "converged":
                print(f"{key:<24}{a[key]:>12}{b[key]:>20}")
                continue
            rel = (b[key] - a[key]) / abs(a[key]) if a[key] else np.nan
            print(f"{key:<24}{a[key]:12.3f}{b[key]:20.3f}{rel:10.1%}")


if __name__ == "__main__":
    main()
