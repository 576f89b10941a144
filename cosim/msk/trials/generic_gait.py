"""A built-in level-walking cycle authored by the project, so a study needs no external data.

Joint angles and the ground reaction are smooth curves through key values that describe
normal adult walking at about 1.3 m/s as textbooks do in words (Winter, *Biomechanics and
Motor Control of Human Movement*, 4th ed., 2009, ch. 5; Perry & Burnfield, *Gait Analysis*,
2nd ed., 2010): heel strike at 0 %, opposite toe-off about 10 %, opposite heel strike 50 %,
toe-off 60 %, next heel strike 100 %. The key values below are round numbers chosen by this
project to match those descriptions; they are not transcribed from any data set.

Sagittal angles of the instrumented leg (degrees at gait percent):

* hip flexion: 30 at heel strike, extending steadily to -10 at 50 %, flexing in swing to a
  peak of about 32 at 85 %, back to 30 at 100 %;
* knee flexion: 5 at heel strike, loading-response peak 18 at 15 %, 5 at 40 %, 38 at toe-off
  (60 %), swing peak 62 at 72 %, 5 at 100 %;
* ankle dorsiflexion: 0 at heel strike, -7 (plantarflexion) at 7 %, +10 at 45 %, -18 just
  after toe-off (62 %), back to 0 by 75 % and held through swing.

Frontal and transverse angles are small (hip adduction +5 deg in loading, -5 deg in swing; hip
and pelvis rotation +-5 deg; pelvis list +-4 deg; subtalar +-4 deg). The other leg repeats the
same curves half a cycle later. The pelvis moves forward at constant speed, rises and falls
twice per cycle by 2 cm (highest at mid-stance) and sways 2 cm toward the stance foot.

Ground reaction on the instrumented foot (stance 0-60 %), in body weights: vertical double hump
(about 1.14 at 12 %, 0.76 at mid-stance, 1.10 at 48 %, zero at heel strike and toe-off), anterior-
posterior braking down to about -0.21 then propulsion up to about +0.21, medial 0.05. Two physical
constraints fix the scale exactly: over a cycle of level walking at constant speed the vertical
impulses of both feet balance the weight, so one foot's vertical impulse is ``m g T / 2``, and
the anterior-posterior impulse is zero. The centre of pressure moves from the heel to the toe,
and the free moment is small.
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline, PchipInterpolator

from cosim.core.frames import Side
from cosim.msk.trials.trial import GaitTrial, other_side, side_suffix

__all__ = ["GenericGaitSettings", "generic_gait"]

G = 9.80665  # standard gravity [m/s^2]


@dataclass(frozen=True)
class GenericGaitSettings:
    """Spatio-temporal parameters of the generic cycle (SI).

    cycle_s : stride time [s]; stride_m : stride length [m]; stance_fraction : toe-off as a
    fraction of the cycle; pelvis_height_m : mean height of the pelvis origin [m];
    step_width_m : lateral distance between the feet [m]; foot_length_m : heel-to-toe travel
    of the centre of pressure [m].
    """

    cycle_s: float = 1.10
    stride_m: float = 1.40
    stance_fraction: float = 0.60
    pelvis_height_m: float = 0.95
    step_width_m: float = 0.16
    foot_length_m: float = 0.20


# Key values (gait percent, degrees) of the instrumented leg, from the module docstring.
_HIP = ((0, 30), (15, 22), (30, 8), (50, -10), (60, -2), (72, 20), (85, 32), (100, 30))
_KNEE = ((0, 5), (15, 18), (40, 5), (50, 12), (60, 38), (72, 62), (87, 30), (100, 5))
_ANKLE = ((0, 0), (7, -7), (25, 4), (45, 10), (55, 0), (62, -18), (75, 0), (90, 1), (100, 0))
_HIP_ADD = ((0, 2), (15, 5), (40, 2), (60, -3), (75, -5), (90, -1), (100, 2))
_HIP_ROT = ((0, 5), (30, 0), (55, -5), (80, 0), (100, 5))
_SUBTALAR = ((0, 0), (10, 4), (40, 2), (60, -4), (80, -1), (100, 0))

# Ground reaction on the stance foot, body weights at stance fraction 0..1 (before scaling).
_FY = ((0.0, 0.0), (0.06, 0.55), (0.20, 1.20), (0.50, 0.80), (0.80, 1.16), (0.93, 0.5),
       (1.0, 0.0))
_FX = ((0.0, 0.0), (0.05, -0.10), (0.15, -0.21), (0.30, -0.12), (0.45, 0.0), (0.62, 0.06),
       (0.83, 0.21), (0.94, 0.07), (1.0, 0.0))
_FZ_MEDIAL = ((0.0, 0.0), (0.05, -0.02), (0.15, 0.05), (0.5, 0.04), (0.85, 0.05), (1.0, 0.0))


def _periodic(keys, percent: NDArray[np.float64]) -> NDArray[np.float64]:
    """Periodic cubic spline through (percent, degrees) keys, evaluated in radians."""
    x, y = np.array(keys, dtype=float).T
    y = y.copy()
    y[-1] = y[0]
    return np.deg2rad(CubicSpline(x, y, bc_type="periodic")(np.mod(percent, 100.0)))


def _stance_curve(keys, s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Shape-preserving (PCHIP) curve through stance keys; zero outside 0 <= s <= 1."""
    x, y = np.array(keys, dtype=float).T
    out = PchipInterpolator(x, y)(np.clip(s, 0.0, 1.0))
    return np.where((s >= 0.0) & (s <= 1.0), out, 0.0)


def _stance_integral(keys) -> float:
    """Integral of a stance curve over s in [0, 1] (exact for the PCHIP piecewise cubic)."""
    x, y = np.array(keys, dtype=float).T
    return float(PchipInterpolator(x, y).integrate(0.0, 1.0))


def generic_gait(body_mass_kg: float = 75.0, n_frames: int = 101, side: Side = Side.RIGHT,
                 settings: GenericGaitSettings = GenericGaitSettings()) -> GaitTrial:
    """The project's generic walking cycle (see the module docstring), heel strike of ``side``
    to its next heel strike.

    Parameters
    ----------
    body_mass_kg : body mass [kg]; the ground reaction scales with the weight ``m g``.
    n_frames : frames from 0 to 100 % inclusive.
    side : the instrumented leg (whose heel strikes at 0 % and whose ground reaction is given).
    settings : spatio-temporal parameters.

    Returns
    -------
    GaitTrial in SI units, OpenSim ground frame (x forward, y up, z right).

    Notes
    -----
    Vertical force ``Fy(s) = c_y m g f_y(s)`` on stance ``s = p / (100 stance_fraction)``, with
    ``c_y`` such that ``int Fy dt = m g T / 2`` (each foot carries half the weight's impulse
    over a symmetric cycle); braking and propulsion are scaled separately so that
    ``int Fx dt = 0`` (constant mean speed).
    """
    if n_frames < 2:
        raise ValueError(f"n_frames must be at least 2, got {n_frames}")
    st = settings
    p = np.linspace(0.0, 100.0, n_frames)
    t = p / 100.0 * st.cycle_s
    ins, opp = side_suffix(side), side_suffix(other_side(side))
    # mirror sign of frontal / transverse quantities: z points to the right
    m = 1.0 if side is Side.RIGHT else -1.0
    coords: dict[str, NDArray[np.float64]] = {}
    for suffix, shift in ((ins, 0.0), (opp, 50.0)):
        q = p - shift
        coords[f"hip_flexion_{suffix}"] = _periodic(_HIP, q)
        coords[f"hip_adduction_{suffix}"] = _periodic(_HIP_ADD, q)
        coords[f"hip_rotation_{suffix}"] = _periodic(_HIP_ROT, q)
        coords[f"knee_angle_{suffix}"] = _periodic(_KNEE, q)
        coords[f"ankle_angle_{suffix}"] = _periodic(_ANKLE, q)
        coords[f"subtalar_angle_{suffix}"] = _periodic(_SUBTALAR, q)
    w = 2.0 * np.pi * p / 100.0
    coords["pelvis_tilt"] = np.deg2rad(-2.0 * np.cos(2.0 * w))
    coords["pelvis_list"] = m * np.deg2rad(4.0 * np.sin(w))
    coords["pelvis_rotation"] = m * np.deg2rad(5.0 * np.cos(w))
    speed = st.stride_m / st.cycle_s
    coords["pelvis_tx"] = speed * t
    coords["pelvis_ty"] = st.pelvis_height_m + 0.02 * np.cos(2.0 * (w - 0.3 * 2.0 * np.pi))
    coords["pelvis_tz"] = m * 0.02 * np.cos(w - 0.3 * 2.0 * np.pi)

    weight = body_mass_kg * G
    stance_s = st.stance_fraction * st.cycle_s
    s = p / (100.0 * st.stance_fraction)
    c_y = 0.5 * st.cycle_s / (stance_s * _stance_integral(_FY))
    fy = c_y * weight * _stance_curve(_FY, s)
    fx_shape = _stance_curve(_FX, s)
    x, y = np.array(_FX, dtype=float).T
    pp = PchipInterpolator(x, y)
    brake = -min(0.0, float(pp.integrate(0.0, 0.45)))
    push = max(0.0, float(pp.integrate(0.45, 1.0)))
    # scale the propulsion so that braking and propulsive impulses cancel
    fx = weight * np.where(s < 0.45, fx_shape, fx_shape * brake / push)
    fz = -m * weight * _stance_curve(_FZ_MEDIAL, s)  # medial = toward the midline
    force = np.stack([fx, fy, fz], axis=1)

    x_mid = float(np.interp(0.5 * st.stance_fraction * st.cycle_s, t, coords["pelvis_tx"]))
    cop_x = x_mid - 0.4 * st.foot_length_m + st.foot_length_m * np.clip(s, 0.0, 1.0)
    point = np.stack([cop_x, np.zeros_like(p), np.full_like(p, m * 0.5 * st.step_width_m)],
                     axis=1)
    torque = np.zeros_like(force)
    torque[:, 1] = -m * 0.006 * weight * np.sin(2.0 * np.pi * np.clip(s, 0.0, 1.0)) * (fy > 0)
    return GaitTrial(name="generic", side=side, body_mass_kg=body_mass_kg, time_s=t,
                     coordinates=coords, grf_force_N=force, grf_point_m=point,
                     grf_torque_Nm=torque, gait_percent=p,
                     notes="cosim generic walking cycle (authored curves, see "
                           "cosim.msk.trials.generic_gait)")
