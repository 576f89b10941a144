"""Cost and agreement of the FDK's analytic ``dr/dz`` against the differenced one it replaces.

    python benchmarks/bench_fdk_jacobian.py [--patella held|free|both] [--repeat 20]

On the generic cycle's solved states (101 frames, ``cr_conforming``, 2 mm mesh,
``cosim.contact.InsertContact``; every 10th frame), with the recruited tensions held: CPU time
per Jacobian of :meth:`FdkKnee.analytic_jacobian` (and of its parts: the muscle geometry, the
path Hessians, the RNEA derivatives) and of :meth:`FdkKnee.differenced_jacobian` (forward
differences, the contacts through their analytic Jacobians, one state evaluation per column),
their ratio, and the largest difference between the two relative to the largest entry (the
forward differences' own error). Prints times and ratios (not a timed test).
"""

import argparse
import cProfile
import functools
import pstats
import time

import numpy as np

from cosim.contact import ContactSettings, InsertContact, evaluate_patellofemoral
from cosim.implant import DESIGNS
from cosim.implant.parametric import build_implant
from cosim.msk.dynamics import right_leg_states
from cosim.msk.fdk import (
    FdkSettings,
    build_knee,
    fdk_trial,
    joint_line_height,
    patellar_geometry,
)
from cosim.msk.fdk.solver import _grf_function
from cosim.msk.knee_cycle import MskSettings, model_for_trial
from cosim.msk.trials.generic_gait import generic_gait


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--patella", choices=("held", "free", "both"), default="both")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--profile", action="store_true", help="cProfile the analytic Jacobians")
    args = ap.parse_args()
    implant = build_implant(DESIGNS["cr_conforming"], element_size=2e-3)
    trial = generic_gait(n_frames=101)
    msk = MskSettings()
    for free in {"held": (False,), "free": (True,), "both": (False, True)}[args.patella]:
        contact = InsertContact(implant, ContactSettings())
        pf = functools.partial(evaluate_patellofemoral, *patellar_geometry(),
                               settings=ContactSettings()) if free else None
        res = fdk_trial(trial, implant, contact, FdkSettings(), msk, patellofemoral=pf)
        lm = model_for_trial(trial, np.asarray(implant.neutral_pose, dtype=float), msk)
        st = right_leg_states(lm, trial, None, msk.filter)
        knee = build_knee(lm, joint_line_height(implant), contact, FdkSettings(), msk,
                          patellofemoral=pf)
        frames = range(0, 101, 10)
        t_ana, t_fd, err = 0.0, 0.0, 0.0
        prof = cProfile.Profile() if args.profile else None
        for i in frames:
            a = (st.q[i], st.v[i], st.a[i], _grf_function(lm, st.grf_force_N[i],
                                                          st.grf_point_m[i],
                                                          st.grf_torque_Nm[i]))
            z = res.pose[i] if not free else np.r_[res.pose[i], res.patella_xi[i]]
            force = res.muscle_force_N[i] - (knee.fixed_force if knee.fixed_force is not None
                                             else 0.0)
            fn = knee.held(a, force)
            ev = fn(z)
            knee.analytic_jacobian(*a, z, force)  # the contact's Jacobian memoised in both
            t0 = time.process_time()
            if prof is not None:
                prof.enable()
            for _ in range(args.repeat):
                ana = knee.analytic_jacobian(*a, z, force)
            if prof is not None:
                prof.disable()
            t1 = time.process_time()
            for _ in range(args.repeat):
                fd = knee.differenced_jacobian(fn, z, ev.residual, None, ev.pf_contact)
            t2 = time.process_time()
            t_ana += t1 - t0
            t_fd += t2 - t1
            err = max(err, float(np.abs(ana - fd).max() / np.abs(fd).max()))
        n = len(frames) * args.repeat
        print(f"{'free' if free else 'held'} patella, {len(frames)} states x {args.repeat}: "
              f"analytic {t_ana / n * 1e3:.2f} ms, differenced ({len(knee.free)} state "
              f"evaluations) {t_fd / n * 1e3:.2f} ms per Jacobian, analytic / differenced "
              f"{t_ana / t_fd:.2f}; largest difference {err:.1e} of the largest entry")
        if prof is not None:
            pstats.Stats(prof).sort_stats("cumulative").print_stats(18)


if __name__ == "__main__":
    main()
