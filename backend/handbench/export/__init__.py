"""Export of a session's (or a study's) joint angles — every filter's and the optical reference's —
and of the sensors' orientations, in the formats of the field (``docs/formats.md``):

- ``csv``: tidy CSV, ``angles.csv`` (:mod:`handbench.export.tidy`);
- ``mot``: OpenSim motions, one per recording and algorithm, with the subject's hand model
  ``hand.osim`` (:mod:`handbench.export.mot`, :mod:`handbench.export.osim`);
- ``sto``: OpenSense quaternion tables, one per recording and filter, with ``hand.osim``
  (:mod:`handbench.export.sto`);
- ``c3d``: the angles as C3D angle points with the glove's events (:mod:`handbench.export.c3d`).

Every export also writes ``export.json`` (units, algorithms and gains, recordings, clocks,
provenance, the files).  No HTTP, no plots.  The file formats live here (an adapter layer: it
reads finished joint angles, :class:`~handbench.export.collect.SessionAngles`); evaluating a
session for them is :mod:`handbench.exporting`'s (:func:`~handbench.exporting.export_session`,
:func:`~handbench.exporting.export_study`), which the CLI and the service call.  Output folders:
:mod:`handbench.export.files`.  The OpenSense joint-angle method (OpenSim's IMU placer and IK on
the hand model) is :mod:`handbench.export.opensense`.
"""

from __future__ import annotations

from handbench.optional import require_opensim

__all__ = ["FORMATS", "check_format", "require_opensim"]

#: format → what it holds (the CLI's and the API's choices)
FORMATS = {
    "csv": "tidy CSV of every algorithm's joint angles (angles.csv)",
    "mot": "OpenSim .mot per recording and algorithm, with the subject's hand model (hand.osim)",
    "sto": "OpenSense quaternion .sto of each sensor's orientation per recording and filter, with hand.osim",
    "c3d": "C3D per recording: the angles as angle points, the glove's events",
}


def check_format(fmt: str) -> str:
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {str(fmt)[:20]!r}; choose from {', '.join(FORMATS)}")
    return fmt
