"""Calibration from tracked measurements: the paper's static-validation experiment.

A measurement folder (:mod:`~.measurements`: ``experiments.yaml`` and one CSV per
experiment, tracked markers or encoder angles) is reduced to postures (:mod:`~.registration`:
tracker to base by Kabsch from the base markers; :mod:`~.angles`: each frame's joint angles
by least squares through the kinematics, averaged over frames with the spread kept), and
the statics are fitted to them (:mod:`~.fit`: ``scipy.optimize.least_squares`` over μ,
k_free and tension offsets with the exact Jacobian from implicit differentiation; standard
errors and a bootstrap interval; train on the unloaded experiments, validate on the rest).
:mod:`~.synth` writes synthetic folders (the paper's six conditions of its Table III).
See docs/calibration.md. Layer: analysis (imports rtrkit.model only).
"""

from rtrkit.analysis.calibration.angles import FrameAngles, fit_frame_angles, marker_positions
from rtrkit.analysis.calibration.errors import CalibrationError, MeasurementFileError
from rtrkit.analysis.calibration.fit import (
    FIT_CHOICES,
    CalibrationResult,
    Estimation,
    ExperimentReport,
    ParameterEstimate,
    calibrate,
    estimate,
    parse_fit,
)
from rtrkit.analysis.calibration.measurements import Experiment, Measurements, load_measurements
from rtrkit.analysis.calibration.registration import Registration, kabsch, to_base
from rtrkit.analysis.calibration.synth import (
    PAPER_CONDITIONS,
    PAPER_TABLE3_ERROR_DEG,
    Condition,
    SynthTruth,
    load_conditions,
    synthesize,
)

__all__ = [
    "FIT_CHOICES",
    "PAPER_CONDITIONS",
    "PAPER_TABLE3_ERROR_DEG",
    "CalibrationError",
    "CalibrationResult",
    "Condition",
    "Estimation",
    "Experiment",
    "ExperimentReport",
    "FrameAngles",
    "MeasurementFileError",
    "Measurements",
    "ParameterEstimate",
    "Registration",
    "SynthTruth",
    "calibrate",
    "estimate",
    "fit_frame_angles",
    "kabsch",
    "load_conditions",
    "load_measurements",
    "marker_positions",
    "parse_fit",
    "synthesize",
    "to_base",
]
