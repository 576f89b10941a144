"""Knee-crossing muscle travel of GC5's muscles (``subject.model``) on cosim's knee against
OpenSim 4.6 on GC5.osim: which part of the knee's kinematics makes the difference.

The `osim` configuration maps GC5's muscle points onto the cosim segments; the cosim knee is a
hinge about the femoral z axis with the held patella (``patella_q``), GC5's is the walker knee
(flexion about an oblique axis, with tibial rotation, adduction and translations that are
functions of the knee angle) and a patella placed by its own coupled joint. Here the cosim
model's twelve knee coordinates (tibiofemoral and patellofemoral) are set, frame by frame, so
that the tibia and the patella move relative to the femur as a chosen kinematics says, and the
muscle-tendon lengths come from cosim's own path code (wraps included):

* ``cosim``: the cosim hinge and held patella (what the `osim` configuration uses: the held
  track fitted to GC5's patella, ``fit_patellar_track``); ``cosim, default track``: the same
  with the generic description's track (before the fit);
* ``GC5 axis``: flexion about GC5's walker-knee flexion axis (its first rotation, through the
  joint origin; secondary rotations and translations left out), GC5's patella;
* ``GC5 knee``: GC5's full walker knee and its patella;
* ``hinge + GC5 patella``: the cosim hinge with GC5's patella;
* ``GC5 knee + held patella``, ``GC5 axis + held patella``: GC5's tibia (full, or its flexion
  axis only) with the cosim patellar track (fitted); ``GC5 axis + default track``: GC5's flexion
  axis with the generic description's track.

OpenSim 4.6 (PyPI ``opensim``, run in a subprocess: its wheel cannot share a process with
cosim) gives the reference lengths at the same knee angles (every other coordinate 0). Printed:
length change from 0 deg [mm] per muscle and knee angle. A measurement only: nothing here
changes a model. Run: ``python benchmarks/knee_axis_travel.py [DATA_DIR]``.
"""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from cosim.core.data_dir import find_data_dir
from cosim.core.frames import Side
from cosim.implant.parametric import build_implant
from cosim.msk.knee_cycle import MskSettings, model_for_trial
from cosim.msk.model import build_model, tibiofemoral_q
from cosim.msk.model_description import load_model_description
from cosim.msk.muscles.geometry import muscle_lengths
from cosim.msk.osim.muscles import osim_muscles, subject_model_settings
from cosim.msk.osim.reader import read_osim
from cosim.msk.trials.generic_gait import generic_gait
from cosim.msk.validation.ps import GC5_OSIM

ANGLES_DEG = (0.0, 30.0, 60.0)
MUSCLES = ("vaslat", "vasmed", "vasint", "recfem", "bflh", "bfsh", "semimem", "gasmed")

OPENSIM = """
import json, sys, math
import opensim as osm
m = osm.Model(sys.argv[1]); s = m.initSystem()
for c in m.getCoordinateSet():
    c.setValue(s, 0.0, False)
out = {}
for deg in json.loads(sys.argv[2]):
    m.getCoordinateSet().get("knee_angle_l").setValue(s, math.radians(deg), True)
    m.realizePosition(s)
    out[str(deg)] = {n: m.getMuscles().get(n + "_l").getLength(s) for n in json.loads(sys.argv[3])}
print(json.dumps(out))
"""


def _rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return pin.exp3(a * angle)


def _mirror(m):
    s = np.diag([1.0, 1.0, -1.0])
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = s @ m[:3, :3] @ s, s @ m[:3, 3]
    return out


def _motions(osim, suffix: str, deg: float) -> dict[str, np.ndarray]:
    """Ground motions (4, 4), right-leg form, that take the tibia / patella from the zero pose
    to knee angle ``deg``: GC5's full knee, its flexion axis only, its patella."""
    zero = osim.body_transforms({n: 0.0 for n in osim.coordinates})
    bent = osim.body_transforms({**{n: 0.0 for n in osim.coordinates},
                                 f"knee_angle_{suffix}": np.radians(deg)})
    knee = next(j for j in osim.joints if j.child == f"tibia_{suffix}")
    first = knee.spatial_transform[0]
    axis_only = np.eye(4)
    axis_only[:3, :3] = _rot(first.axis, first.value({f"knee_angle_{suffix}": np.radians(deg)}))
    f = zero[f"femur_{suffix}"]
    tib_axis = f @ knee.parent_M_frame @ axis_only @ np.linalg.inv(knee.child_M_frame)
    out = {"tibia": bent[f"tibia_{suffix}"] @ np.linalg.inv(zero[f"tibia_{suffix}"]),
           "tibia_axis": tib_axis @ np.linalg.inv(zero[f"tibia_{suffix}"]),
           "patella": bent[f"patella_{suffix}"] @ np.linalg.inv(zero[f"patella_{suffix}"])}
    return {k: _mirror(v) for k, v in out.items()}


def _solve(lm, data, q, idx, joint, target):
    """Coordinates ``q[idx]`` that put ``joint``'s frame at the ground placement ``target``."""
    tgt = pin.SE3(target[:3, :3], target[:3, 3])

    def residual(x):
        qq = q.copy()
        qq[idx] = x
        pin.forwardKinematics(lm.model, data, qq)
        return pin.log6(data.oMi[joint].inverse() * tgt).vector

    sol = least_squares(residual, q[idx], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    out = q.copy()
    out[idx] = sol.x
    return out, float(np.abs(sol.fun).max())


def main(argv) -> int:
    root = find_data_dir(argv[1] if len(argv) > 1 else None)
    if root is None or not (root / GC5_OSIM).is_file():
        print("needs the Grand Challenge PS data (argument or COSIM_DATA_DIR)", file=sys.stderr)
        return 2
    side, suffix = Side.LEFT, "l"
    path = root / GC5_OSIM
    osim = read_osim(path)
    implant = build_implant(element_size=2e-3)
    settings = MskSettings(**subject_model_settings(path, side))
    lm = model_for_trial(generic_gait(75.0, 11, side), implant.neutral_pose, settings)
    d = load_model_description(settings.model_path).scaled(
        75.0, settings.height_m, settings.segment_lengths_m, settings.joint_locations_m)
    plain = build_model(replace(d, muscles=osim_muscles(osim, side, d,
                                                        implant.neutral_pose).muscles),
                        implant.neutral_pose)
    data = lm.model.createData()
    names = list(lm.muscle_names)
    pick = [names.index(m) for m in MUSCLES]
    q0 = lm.neutral_q()
    pin.forwardKinematics(lm.model, data, q0)
    tib, pat = lm.joint_ids["tibiofemoral"], lm.joint_ids["patellofemoral"]
    tib0 = data.oMi[tib].homogeneous.copy()
    pat0 = data.oMi[pat].homogeneous.copy()
    lengths = {k: {} for k in ("cosim, default track", "GC5 axis + default track", "cosim",
                               "GC5 axis + held patella",
                               "GC5 axis", "GC5 knee", "hinge + GC5 patella",
                               "GC5 knee + held patella")}
    worst = 0.0
    for deg in ANGLES_DEG:
        th = np.radians(deg)
        pose = np.array(implant.neutral_pose, float)
        pose[0] = th
        hinge = q0.copy()
        hinge[lm.tibiofemoral] = tibiofemoral_q(pose)
        hinge[lm.patellofemoral] = lm.held_patella(np.array([th]))[0]
        q_plain = hinge.copy()
        q_plain[plain.patellofemoral] = plain.held_patella(np.array([th]))[0]
        lengths["cosim, default track"][deg] = muscle_lengths(plain, q_plain)[pick]
        mo = _motions(osim, suffix, deg)
        full, e1 = _solve(lm, data, hinge, lm.tibiofemoral, tib, mo["tibia"] @ tib0)
        axis, e2 = _solve(lm, data, hinge, lm.tibiofemoral, tib, mo["tibia_axis"] @ tib0)
        axis_plain = axis.copy()
        axis_plain[plain.patellofemoral] = q_plain[plain.patellofemoral]
        lengths["GC5 axis + default track"][deg] = muscle_lengths(plain, axis_plain)[pick]
        gp, e3 = _solve(lm, data, hinge, lm.patellofemoral, pat, mo["patella"] @ pat0)
        worst = max(worst, e1, e2, e3)
        both = full.copy()
        both[lm.patellofemoral] = gp[lm.patellofemoral]
        ax = axis.copy()
        ax[lm.patellofemoral] = gp[lm.patellofemoral]
        for key, q in (("cosim", hinge), ("GC5 axis + held patella", axis), ("GC5 axis", ax),
                       ("GC5 knee", both),
                       ("hinge + GC5 patella", gp), ("GC5 knee + held patella", full)):
            lengths[key][deg] = muscle_lengths(lm, q)[pick]
    ref = json.loads(subprocess.run([sys.executable, "-c", OPENSIM, str(path),
                                     json.dumps(ANGLES_DEG), json.dumps(MUSCLES)],
                                    capture_output=True, text=True, check=True
                                    ).stdout.strip().splitlines()[-1])
    print(f"GC5.osim {side.value} leg, hip and ankle at 0; pose fit residual {worst:.1e} "
          "(SE3 log)")
    print("length change from 0 deg [mm]: " + ", ".join(f"{d:g} deg" for d in ANGLES_DEG[1:]))
    print(f"{'kinematics':26s}" + "".join(f"{m:>16s}" for m in MUSCLES))
    for key, table in lengths.items():
        row = [" / ".join(f"{1e3 * (table[d][k] - table[0.0][k]):+.1f}" for d in ANGLES_DEG[1:])
               for k in range(len(MUSCLES))]
        print(f"{key:26s}" + "".join(f"{r:>16s}" for r in row))
    row = [" / ".join(f"{1e3 * (ref[str(d)][m] - ref[str(0.0)][m]):+.1f}" for d in ANGLES_DEG[1:])
           for m in MUSCLES]
    print(f"{'OpenSim 4.6 (GC5.osim)':26s}" + "".join(f"{r:>16s}" for r in row))
    print("length at 0 deg [mm], GC5 knee vs OpenSim: " + ", ".join(
        f"{m} {1e3 * lengths['GC5 knee'][0.0][k]:.1f} / {1e3 * ref[str(0.0)][m]:.1f}"
        for k, m in enumerate(MUSCLES)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
