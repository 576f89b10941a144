"""The study's subject model scaled from a static trial (``subject.scale_setup_path``).

With an OpenSim ScaleTool setup the generic ``subject.model`` is scaled as ScaleTool's
ModelScaler does (:mod:`cosim.msk.scaling`: measurement factors from the setup's static marker
file and time range, the setup's subject mass) and written as an ``.osim``
(:func:`cosim.msk.readers.scaled_osim.write_scaled_osim`) to ``subject_dir``; the returned
config names that file as ``subject.model`` (its muscles and segment lengths drive the msk
stage, and it is the marker-IK model unless ``ik_model_path`` is set). When the setup applies
its MarkerPlacer, the scaled model's markers (except those marked ``fixed``) are first placed
on the placer's static trial (:func:`cosim.msk.scaling.placed_on_static`). A study writes it to
``DIR/subject/``; without a folder (``cosim check``, re-solving a stored epoch) it goes to a
temporary folder removed when the process ends.
"""

import atexit
import logging
import shutil
import tempfile
from pathlib import Path

import numpy as np

from cosim.core.errors import InputError
from cosim.msk.osim import read_osim
from cosim.msk.readers.markers import read_markers
from cosim.msk.readers.scale_setup import read_scale_setup
from cosim.msk.readers.scaled_osim import fixed_markers, write_scaled_osim
from cosim.msk.scaling import placed_on_static, scale_factors, scaled_model
from orchestrator.config import StudyConfig

__all__ = ["scaled_model_path", "with_scaled_subject"]

log = logging.getLogger(__name__)


def scaled_model_path(config: StudyConfig, subject_dir: Path) -> Path:
    """Where the scaled subject model of ``config`` is written in ``subject_dir``."""
    return Path(subject_dir) / f"{Path(config.subject.model).stem}_scaled.osim"


def with_scaled_subject(config: StudyConfig, subject_dir: str | Path | None = None
                        ) -> StudyConfig:
    """``config`` with ``subject.model`` the scaled model written to ``subject_dir`` (module
    docstring); ``config`` itself when it has no ``subject.scale_setup_path``."""
    s = config.subject
    if s.scale_setup_path is None:
        return config
    for name in ("model", "scale_setup_path"):
        path = getattr(s, name)
        if not Path(path).is_file():
            raise InputError("file not found", f"subject.{name}: {path}")
    if subject_dir is None:
        subject_dir = tempfile.mkdtemp(prefix="cosim-subject-")
        atexit.register(shutil.rmtree, subject_dir, True)
    setup = read_scale_setup(s.scale_setup_path)

    def static(marker_file: str):
        path = Path(s.scale_setup_path).parent / marker_file
        if not path.is_file():
            raise InputError(f"the static marker file {marker_file!r} of the ScaleTool setup "
                             "is not found (relative to the setup)",
                             f"subject.scale_setup_path: {s.scale_setup_path}")
        return read_markers(path, s.lab_frame.value)

    osim = read_osim(s.model)
    trial = static(setup.marker_file)
    factors = scale_factors(osim, trial, setup.measurements, setup.time_range_s)
    locations = None
    if setup.placement is not None:
        p = setup.placement
        scaled = scaled_model(osim, factors, setup.mass_kg)
        placed, result = placed_on_static(
            scaled, static(p.marker_file) if p.marker_file else trial, p.weights,
            p.time_range_s, fixed_markers(s.model))
        locations = {n: m.location_m for n, m in placed.markers.items()
                     if not np.array_equal(m.location_m, scaled.markers[n].location_m)}
        log.info("markers placed on the static pose (IK marker RMS %.1f mm before placement)",
                 1e3 * float(result.marker_rms_m[0]))
    out = write_scaled_osim(s.model, scaled_model_path(config, subject_dir), factors,
                            setup.mass_kg, locations)
    log.info("subject model %s scaled from %s (%s; mass %s kg) -> %s", Path(s.model).name,
             Path(trial.source).name, ", ".join(f"{b} {v:.4f}" for b, v in factors.items()),
             setup.mass_kg, out)
    return config.model_copy(update={"subject": s.model_copy(update={"model": out})})
