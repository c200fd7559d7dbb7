"""Evaluating a session (or a study) for an export and writing it: the orchestration above the
file formats of :mod:`handbench.export` (``docs/formats.md``).  The CLI, the service and the
dashboard call :func:`export_session` / :func:`export_study`."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from handbench.export import check_format
from handbench.export.collect import OPTICAL, SessionAngles, check_filters, collect
from handbench.jsonio import dumps

__all__ = ["export_session", "export_steps", "export_study", "write_export"]


def _writer(fmt: str):
    from handbench.export.c3d import write_c3d_session
    from handbench.export.mot import write_mot_session
    from handbench.export.sto import write_sto_session
    from handbench.export.tidy import write_tidy_csv

    return {"csv": write_tidy_csv, "mot": write_mot_session, "sto": write_sto_session, "c3d": write_c3d_session}[fmt]


def export_steps(n_recordings: int, n_filters: int, fmt: str) -> int:
    """How many times :func:`export_session` calls ``progress`` (for a progress bar's total)."""
    return n_recordings * (n_filters + 2)  # each filter, the optical reference (or its absence), the file(s)


def _sidecar(sa: SessionAngles, fmt: str, files: list[Path], out: Path) -> dict:
    from handbench.filters.registry import labels

    lab = labels()
    recs = []
    for r in sa.recordings:
        entry = {"id": r.id, "kind": r.kind, "rate_hz": r.rate_hz, "samples": int(r.t_s.shape[0]),
                 "t0_s": float(r.t_s[0]), "t1_s": float(r.t_s[-1]), "events": len(r.events)}
        if r.optical_rad is not None:
            entry["optical"] = {"frames": int(r.optical_t_s.shape[0]), "dofs": list(r.optical_dofs),
                                "vicon_clock": r.vicon_sync}
        recs.append(entry)
    return {
        "format": "handbench-export", "version": 1, "written_as": fmt, "subject": sa.subject,
        "hand_length_m": sa.hand_length_m,
        "units": {"time": "s (the glove's clock; the optical reference's VICON frames put on it by the synchronisation: "
                          "frame j at offset_s + j / (rate (1 + drift)))",
                  "angle": "deg" if fmt != "sto" else None, "quaternion": "w,x,y,z, unit" if fmt == "sto" else None},
        "joint_angles_method": sa.method, "dofs": list(sa.model.joint_names),
        "algorithms": {**{f: {"label": lab.get(f, f), "params": sa.params[f]} for f in sa.filters},
                       **({} if fmt == "sto" else {OPTICAL: {"label": "optical reference (VICON markers through "
                                                                     "handbench's marker model)"}})},
        "recordings": recs, "provenance": sa.provenance,
        "files": sorted(str(p.relative_to(out)) for p in files),
    }


def write_export(sa: SessionAngles, out: str | Path, fmt: str, progress=None) -> list[Path]:
    """Write ``sa`` in ``fmt`` into the folder ``out`` (which must exist), and ``export.json``."""
    from handbench.export.files import write_text

    out = Path(out)
    files = _writer(check_format(fmt))(sa, out, progress)
    files.append(write_text(out / "export.json", dumps(_sidecar(sa, fmt, files, out), indent=1) + "\n"))
    return files


def export_session(session: str | Path | None, out: str | Path, fmt: str, *, recordings: Sequence[str] | None = None,
                   filters: Sequence[str] | None = None, overrides: dict[str, dict] | None = None,
                   method: str = "anatomical", force: bool = False, evaluator=None,
                   progress: Callable[[str], None] | None = None) -> list[Path]:
    """Export one session (a folder or .zip) into the folder ``out`` (created; refused when it
    holds anything unless ``force``).  ``recordings`` default to the measured ones, ``filters`` to
    every registered filter; ``evaluator``: an :class:`~handbench.pipeline.Evaluator` of the
    session to reuse (its caches; ``session`` is then not read and may be None).  Returns the
    files written."""
    from handbench.export.files import check_out_dir, prepare_out_dir
    from handbench.pipeline import Evaluator

    check_format(fmt)
    filters = check_filters(filters)
    check_out_dir(out, force=force)  # before the work
    ev = evaluator or Evaluator(session, method=method)
    sa = collect(ev, filters, overrides, recordings, orientations=fmt == "sto", progress=progress)
    folder = prepare_out_dir(out, force=force)
    return write_export(sa, folder, fmt, progress)


def export_study(paths, out: str | Path, fmt: str, *, filters: Sequence[str] | None = None,
                 overrides: dict[str, dict] | None = None, method: str = "anatomical", force: bool = False,
                 progress: Callable[[str], None] | None = None, on_session: Callable[[str], None] | None = None) -> dict:
    """Export every session of a study (:func:`handbench.pipeline.find_sessions`) into
    ``out/<subject>/``.  A session that cannot be exported is left out with its reason (as a
    study's report does).  Returns ``{"written": {subject: [files]}, "excluded": [{session, reason}]}``; ``on_session(path)`` after each
    session, written or not."""
    from handbench.export.files import prepare_out_dir, unique_names
    from handbench.io.session import SessionError
    from handbench.pipeline import Evaluator
    from handbench.study import find_sessions

    check_format(fmt)
    filters = check_filters(filters)
    sessions = find_sessions(paths)
    root = prepare_out_dir(out, force=force)
    written: dict[str, list[Path]] = {}
    excluded = []
    names: dict[str, str] = {}
    for s in sessions:
        try:
            ev = Evaluator(s, method=method)
            sa = collect(ev, filters, overrides, None, orientations=fmt == "sto", progress=progress)
        except SessionError as e:
            excluded.append({"session": str(s), "reason": "invalid session: " + "; ".join(str(i) for i in e.issues[:3])})
        except ValueError as e:
            excluded.append({"session": str(s), "reason": str(e)})
        else:
            if sa.subject in written:
                excluded.append({"session": str(s), "reason": f"a second session of subject {sa.subject}"})
            else:
                names = unique_names([*names, sa.subject])
                folder = root / names[sa.subject]
                folder.mkdir(exist_ok=True)
                written[sa.subject] = write_export(sa, folder, fmt, progress)
        if on_session:
            on_session(str(s))
    return {"written": written, "excluded": excluded}
