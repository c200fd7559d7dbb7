"""Calibration of a session (Kieliba et al. §II.E.2 steps 1–3): Savitzky–Golay filtering, Tedaldi
accelerometer/gyroscope calibration, magnetometer ellipsoid fit, anatomical calibration."""

from handbench.calibration.inertial import CalibrationDataError
from handbench.calibration.session import SessionCalibration, calibrate_session, load_calibration, save_calibration

__all__ = ["CalibrationDataError", "SessionCalibration", "calibrate_session", "load_calibration", "save_calibration"]
