"""C3D motion-capture files through ezc3d: marker trajectories (m) and analog channels.

Marker positions are converted from ``POINT:UNITS`` (mm or m) to metres; they stay in the
laboratory frame of the file (often z up, unlike OpenSim's y up). Residuals < 0 mark a
marker not seen in that frame; those positions become NaN. The force plates' outlines
(``FORCE_PLATFORM:CORNERS``, in ``POINT:UNITS``) are converted to metres in the same frame.
"""

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cosim.core.arrays import readonly
from cosim.core.errors import InputError
from cosim.msk.trials.readers._text import existing_file
from cosim.msk.trials.readers.trc import MarkerData

__all__ = ["C3dData", "read_c3d"]

_UNIT_TO_M = {"mm": 1e-3, "m": 1.0, "cm": 1e-2}


@dataclass(frozen=True)
class C3dData:
    """Content of a C3D file.

    Attributes
    ----------
    markers : marker trajectories [m], lab frame; ``markers.time_s`` starts at 0.
    first_frame : the file's first point frame number (1-based, as in the header).
    analog_rate_Hz : analog sampling rate [Hz] (0 when the file has no analog data).
    analogs : label -> (m,) analog channel values in the file's units.
    n_force_plates : ``FORCE_PLATFORM:USED``.
    plate_corners_m : (n_force_plates, 4, 3) corners of each plate's top surface [m], lab
        frame, in the file's order (empty when the file has no ``FORCE_PLATFORM:CORNERS``).
    """

    markers: MarkerData
    first_frame: int
    analog_rate_Hz: float
    analogs: dict[str, NDArray[np.float64]]
    n_force_plates: int
    plate_corners_m: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 4, 3)))

    def __post_init__(self):
        object.__setattr__(self, "analogs", {k: readonly(v, float)
                                             for k, v in self.analogs.items()})
        object.__setattr__(self, "plate_corners_m", readonly(self.plate_corners_m, float))


def _param(params, group: str, name: str, default=None):
    try:
        return params[group][name]["value"]
    except KeyError:
        return default


def read_c3d(path) -> C3dData:
    """Read a ``.c3d`` file (markers in metres, analog channels as stored)."""
    try:
        import ezc3d
    except ImportError:
        raise InputError("reading C3D needs the optional package ezc3d: "
                         "pip install 'cosim-knee[c3d]'", str(path)) from None
    p = existing_file(path, (".c3d",))
    src = str(p)
    try:
        c = ezc3d.c3d(str(p))
    except Exception as exc:  # ezc3d raises plain RuntimeErrors for corrupt files
        raise InputError(f"cannot read C3D ({exc})", src) from None
    params = c["parameters"]
    units = _param(params, "POINT", "UNITS", ["mm"])
    unit = (units[0] if len(units) else "mm").strip().lower()
    if unit not in _UNIT_TO_M:
        raise InputError(f"POINT:UNITS must be one of {sorted(_UNIT_TO_M)}, got {unit!r}", src)
    rate = float(_param(params, "POINT", "RATE", [0.0])[0])
    if rate <= 0:
        raise InputError("POINT:RATE missing or not positive", src)
    labels = [x.strip() for x in _param(params, "POINT", "LABELS", [])]
    pts = np.asarray(c["data"]["points"], dtype=float)  # (4, n_markers, n_frames)
    resid = c["data"]["meta_points"]["residuals"] if "meta_points" in c["data"] else None
    xyz = pts[:3].transpose(1, 2, 0) * _UNIT_TO_M[unit]  # (n_markers, n_frames, 3)
    if resid is not None:
        xyz[np.asarray(resid)[0] < 0] = np.nan
    n_frames = xyz.shape[1]
    markers = {lab: xyz[k] for k, lab in enumerate(labels[: xyz.shape[0]])}
    md = MarkerData(src, rate, np.arange(n_frames) / rate, markers)
    an = np.asarray(c["data"]["analogs"], dtype=float)
    a_labels = [x.strip() for x in _param(params, "ANALOG", "LABELS", [])]
    analogs = {lab: an[0, k] for k, lab in enumerate(a_labels[: an.shape[1]])} if an.size else {}
    a_rate = float(_param(params, "ANALOG", "RATE", [0.0])[0]) if analogs else 0.0
    n_fp = int(_param(params, "FORCE_PLATFORM", "USED", [0])[0])
    corners = np.asarray(_param(params, "FORCE_PLATFORM", "CORNERS", []), dtype=float)
    if corners.size and corners.shape[:2] == (3, 4) and n_fp:
        corners = corners.reshape(3, 4, -1)[:, :, :n_fp].transpose(2, 1, 0) * _UNIT_TO_M[unit]
    elif corners.size:
        raise InputError(f"FORCE_PLATFORM:CORNERS has shape {corners.shape}, expected "
                         "(3, 4, plates)", src)
    else:
        corners = np.empty((0, 4, 3))
    return C3dData(md, int(c["header"]["points"]["first_frame"]) + 1, a_rate, analogs, n_fp,
                   corners)
