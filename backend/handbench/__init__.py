"""handbench — how well does an IMU sensing glove reconstruct the hand?

The numerical core (``handbench.kinematics``, ``handbench.filters``) works on numpy arrays in SI
units, float64, time on axis 0, quaternions scalar-first (``wxyz``).  It never touches HTTP or
plots.  See ``handbench.kinematics.frames`` for the one earth frame used inside.
"""

__version__ = "0.1.0"

from handbench import _numba_cache  # noqa: E402  (numba's cache keyed on the whole package's source)

_numba_cache.configure()
