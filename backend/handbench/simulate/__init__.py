"""Simulated sensors with known truth (for tests, the bench and, later, whole glove sessions).

The names below are imported at their first use: importing a submodule (the command line's
:mod:`handbench.simulate.effects`) does not pull in the IMU simulator and scipy."""

__all__ = ["ImuNoise", "MPU9150", "simulate_imu", "smooth_orientations"]


def __getattr__(name: str):
    if name in __all__:
        from handbench.simulate import imu

        return getattr(imu, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
