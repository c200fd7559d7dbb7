"""``handbench`` command line.  Thin: parse, call the pipeline (:mod:`handbench.pipeline`, :mod:`handbench.study`, …), print."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence

from handbench import __version__
from handbench.filters import FILTERS, PAPER_FILTERS
from handbench.jsonio import dumps as strict_json
from handbench.kinematics.joints import METHODS
from handbench.simulate.effects import EFFECTS as REALISM_EFFECTS


def _parse_value(name: str, text: str, kind: str):
    if kind == "bool":
        low = text.strip().lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"--set {name}: expected true or false, got {text!r}")
    try:
        return int(text) if kind == "int" else float(text)
    except ValueError:
        raise ValueError(f"--set {name}: expected a number, got {text!r}") from None


def parse_overrides(filter_name: str, items: Sequence[str]) -> dict[str, object]:
    """``["beta=0.12", ...]`` → ``{"beta": 0.12}`` typed by the params dataclass; clear errors."""
    cls = FILTERS[filter_name][0]
    fields = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    out: dict[str, object] = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--set expects NAME=VALUE, got {item!r}")
        name, _, text = item.partition("=")
        name = name.strip()
        if name not in fields:
            raise ValueError(f"--set {name}: not a parameter of {filter_name}; "
                             f"valid: {', '.join(fields)}")
        out[name] = _parse_value(name, text, fields[name])
    return out


def _print_session_error(where, e) -> int:
    """Report an invalid session (every problem, one a line) and return the exit code 1."""
    print(f"{where}: not a valid session ({len(e.issues)} problem(s))", file=sys.stderr)
    for issue in e.issues:
        print(f"  - {issue}", file=sys.stderr)
    return 1


def _cmd_broad(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from handbench.benchmarks.broad import run_broad

    overrides = parse_overrides(args.filter, args.set or [])
    with tqdm(total=len(args.files), desc=f"{args.filter} on BROAD", unit="trial",
              file=sys.stderr, disable=None) as bar:
        result = run_broad(args.files, args.filter, overrides, progress=lambda _name: bar.update(1))
    if args.json:
        doc = {"trials": result["trials"], "mean_total_rmse_deg": result["mean_total_rmse_deg"],
               "filter": result["filter"], "params": result["params"]}
        print(strict_json(doc, indent=2))
        return 0
    print(f"filter: {result['filter']}  params: " +
          ", ".join(f"{k}={v}" for k, v in result["params"].items()))
    print(f"{'trial':<52} {'total':>8} {'heading':>8} {'incl.':>8}   (RMSE, deg)")
    for t in result["trials"]:
        print(f"{t['name']:<52} {t['total_rmse_deg']:8.3f} {t['heading_rmse_deg']:8.3f} "
              f"{t['inclination_rmse_deg']:8.3f}")
    print(f"{'mean':<52} {result['mean_total_rmse_deg']:8.3f}")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from handbench.simulate.realism import Realism, parse_without
    from handbench.simulate.session import simulate_study

    realism = Realism.named(args.realism).without(*parse_without(args.without))  # a bad name: exit 2
    with tqdm(total=args.subjects, desc="simulating subjects", unit="subject", file=sys.stderr,
              disable=None) as bar:
        paths = simulate_study(args.out, args.subjects, args.seed, args.protocol, args.format,
                               workers=args.workers, progress=lambda _name: bar.update(1),
                               gyro_bias_rw_deg=args.gyro_bias_rw, realism=realism, first_subject=args.first_subject)
    for p in paths:
        print(p)
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from handbench.io.check import check_lines, summarise
    from handbench.io.session import SessionError, load_session

    try:
        session = load_session(args.session)
    except SessionError as e:
        if args.json:
            print(strict_json({"valid": False, "errors": [vars(i) for i in e.issues]}, indent=2))
            return 1
        return _print_session_error(args.session, e)
    doc = summarise(session)
    if args.json:
        print(strict_json(doc, indent=2))
        return 0
    print("\n".join(check_lines(doc)))
    return 0


def _cmd_import(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from handbench.io.importer import ImporterError, Mapping, discover, import_folder
    from handbench.io.importer.convert import list_files
    from handbench.model.hand import load_hand_model

    if args.mapping is None and not args.detect:
        raise ValueError("give --mapping FILE, or --detect (to propose one; with --mapping, for the columns it does not name)")
    mapping = None
    if args.mapping:
        path = Path(args.mapping)
        if not path.is_file():
            raise ValueError(f"{path}: no such mapping file")
        mapping = Mapping.loads(path.read_bytes(), name=path.name)
    kinds = {}
    for item in args.kind or []:
        rid, eq, kind = item.partition("=")
        if not eq:
            raise ValueError(f"--kind expects RECORDING=KIND, got {item!r}")
        kinds[rid.strip()] = kind.strip()
    src = Path(args.source)
    if not src.is_dir():
        raise ValueError(f"{src}: no such folder")
    try:
        n = len(discover(list_files(src), folder_name=src.name, sensor_files=mapping.sensor_files if mapping else {},
                         sensors=load_hand_model().sensor_names))
    except ImporterError as e:
        return _print_import_error(args.source, e)
    with tqdm(total=3 * n, desc="importing", unit="step", file=sys.stderr, disable=None) as bar:
        try:
            out, used, _ = import_folder(src, args.out, mapping=mapping, detect=args.detect, subject=args.subject,
                                         hand_length_m=args.hand_length, kinds=kinds,
                                         progress=lambda step: (bar.set_postfix_str(step[:40]), bar.update(1)))
        except ImporterError as e:
            bar.close()
            return _print_import_error(args.source, e)
    if args.save_mapping:
        target = Path(args.save_mapping)
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_text(used.dumps(), encoding="utf-8")
        tmp.replace(target)
        print(f"mapping written: {target}")
    print(f"session written: {out}")
    args.session, args.json = str(out), False
    return _cmd_check(args)


def _print_import_error(where, e) -> int:
    print(f"{where}: cannot import ({len(e.issues)} problem(s))", file=sys.stderr)
    for issue in e.issues:
        print(f"  - {issue}", file=sys.stderr)
    return 1


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from handbench.calibration import calibrate_session, save_calibration
    from handbench.calibration.session import to_dict
    from handbench.io.session import SessionError, load_session

    try:
        session = load_session(args.session)
    except SessionError as e:
        return _print_session_error(args.session, e)
    n_steps = 2 * len(session.recordings[0].glove.sensors) + 1
    with tqdm(total=n_steps, desc="calibrating", unit="step", file=sys.stderr, disable=None) as bar:
        cal = calibrate_session(session, progress=lambda _s: bar.update(1))
    stored = None
    if Path(args.session).is_dir():
        stored = save_calibration(cal, args.session)
    if args.json:
        doc = to_dict(cal)
        doc["stored"] = str(stored) if stored else None
        for m in doc["magnetometer"].values():  # the figure samples are not parameters
            m.pop("sample_raw"), m.pop("sample_cal")
        print(strict_json(doc, indent=1))
        return 0
    print(f"calibration of session {session.subject_id}" + (f" (stored in {stored})" if stored else
                                                           " (a .zip: not stored)"))
    print(f"{'sensor':<7} {'statics':>7} {'acc scale (K-1, %)':>22} {'acc bias (m/s²)':>24} {'|a|-g rms':>10} "
          f"{'gyr scale (K-1, %)':>22} {'gyr bias (°/s)':>22} {'grav. rms':>10}")
    for s in cal.sensors:
        c = cal.inertial[s]
        fmt3 = lambda v, f: " ".join(f"{x:{f}}" for x in v)  # noqa: E731
        print(f"{s:<7} {c.n_static:>7} {fmt3(100 * (c.acc_K - 1), '+6.3f'):>22} {fmt3(c.acc_bias_m_s2, '+7.4f'):>24} "
              f"{c.acc_norm_rms_after_m_s2:9.4f}  {fmt3(100 * (c.gyr_K - 1), '+6.3f'):>22} "
              f"{fmt3(__import__('numpy').degrees(c.gyr_bias_rad_s), '+6.3f'):>22} {c.gyr_gravity_rms_after_deg:8.3f}°")
    print(f"\n{'magnetometer':<13} {'hard iron':>28} {'|B|':>8} {'spread before':>14} {'after':>7}")
    for s, m in cal.magnetometer.items():
        print(f"{s:<13} {' '.join(f'{x:+8.2f}' for x in m.hard_iron):>28} {m.field_norm:8.2f} "
              f"{100 * m.norm_spread_before:13.2f}% {100 * m.norm_spread_after:6.2f}%")
    print(f"\n{'anatomical':<11} {'∠(x,z)-90°':>10}  z axis from")
    for i, s in enumerate(cal.sensors):
        print(f"{s:<11} {cal.anatomical.z_orthogonality_deg[i]:9.2f}°  {cal.anatomical.z_source[i]}")
    for w in cal.warnings:
        print(f"warning: {w}")
    return 0


def gain_example(grid: bool = False) -> str:
    """``FILTER.GAIN=VALUE`` for the first registered filter with a linear-scale gain, half way up its
    slider from the default (``grid``: ``FILTER.GAIN=DEFAULT,VALUE``), for help texts."""
    from handbench.filters.registry import registry

    found = [(name, g, spec_, d) for name, s in registry().items() for g, spec_, d in s.gains()]
    for name, g, spec_, d in sorted(found, key=lambda x: x[2].scale != "linear"):
        v = float(f"{(d + spec_.hi) / 2:.2g}")
        return f"{name}.{g}={d:g},{v:g}" if grid else f"{name}.{g}={v:g}"
    return "FILTER.GAIN=VALUE"


def parse_dotted_overrides(items: Sequence[str], filters: Sequence[str]) -> dict[str, dict[str, object]]:
    """``["FILTER.GAIN=VALUE", ...]`` → ``{FILTER: {GAIN: VALUE}}``."""
    out: dict[str, dict[str, object]] = {}
    for item in items:
        name, dot, rest = item.partition(".")
        if not dot or "=" not in rest:
            raise ValueError(f"--set expects FILTER.NAME=VALUE (e.g. {gain_example()}), got {item!r}")
        if name not in FILTERS:
            raise ValueError(f"--set {item}: unknown filter {name!r}; choose one of {', '.join(FILTERS)}")
        if name not in filters:
            raise ValueError(f"--set {item}: {name} is not among --filters ({', '.join(filters)})")
        out.setdefault(name, {}).update(parse_overrides(name, [rest]))
    return out


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from handbench.io.session import SessionError
    from handbench.pipeline import TABLE_II_FIELDS, Evaluator

    filters = args.filters or list(PAPER_FILTERS)
    overrides = parse_dotted_overrides(args.set or [], filters)
    with tqdm(total=1 + len(filters), desc="evaluating", unit="step", file=sys.stderr, disable=None) as bar:
        try:
            ev = Evaluator(args.session, method=args.method)
        except SessionError as e:
            bar.close()
            return _print_session_error(args.session, e)
        bar.update(1)
        result = ev.evaluate(filters, overrides, traces=args.json is not None, progress=lambda _n: bar.update(1))
    if args.json:
        out = Path(args.json)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(strict_json(result), encoding="utf-8")
        tmp.replace(out)
    from handbench.metrics.table_ii import metric

    print(f"session {result['session']} — joint angles: {result['method']}")
    print(f"{'':<40}" + "".join(f"{a:>12}" for a in filters))
    for k in TABLE_II_FIELDS:
        m = metric(k)
        print(f"{m.short + f' ({m.unit})':<40}" + "".join(f"{result['algorithms'][a]['table_ii'][k]:12.{m.digits}f}"
                                                          for a in filters))
    for rid, c in result["sync"].items():
        print(f"sync {rid}: VICON starts {c['offset_s']:.4f} s into the glove recording, clock drift {1e6 * c['drift']:+.0f} ppm")
    if args.json:
        print(f"written: {args.json}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from handbench.io.session import SessionError
    from handbench.report import table_ii_rows, write_csv, write_html, write_json, write_pdf
    from handbench.study import find_sessions, run_study

    filters = args.filters or list(PAPER_FILTERS)
    overrides = parse_dotted_overrides(args.set or [], filters)
    n = len(find_sessions(args.studies))
    with tqdm(total=n, desc="evaluating subjects", unit="subject", file=sys.stderr, disable=None) as bar:
        try:
            study = run_study(args.studies, filters, overrides, method=args.method,
                              progress=lambda _s: bar.update(1))
        except SessionError as e:
            bar.close()
            return _print_session_error("study", e)
    replay = None
    if args.replay:
        from handbench.report.replay import study_replay

        replay = study_replay(study)
    written = [write_html(study, args.out, replay)]
    if args.pdf:
        written.append(write_pdf(study, args.pdf))
    if args.csv:
        written += write_csv(study, args.csv)
        written.append(write_json(study, f"{args.csv}/study.json"))
    print(f"Table II — {len(study['subjects'])} subjects")
    for r in table_ii_rows(study):
        print(f"{r['label']:<42}" + "".join(f"{c:>16}" for c in r["cells"]) + f"   {r['test']}")
    from handbench.report.export import icc_summary_rows, synergy_rows

    icc_rows = icc_summary_rows(study)
    if icc_rows:  # beyond the paper: each DoF with its CI in the CSV's icc.csv
        print("Internal consistency (ICC(2,1) / ICC(3,1), median [range] over the DoFs)")
        for r in icc_rows:
            print(f"  {r['analysis']:<24}{r['algorithm']:<10}{r['icc2']:>22}{r['icc3']:>22}")
    syn = synergy_rows(study)
    if syn:
        ks = study["synergies"]["ks"]
        print("Kinematic synergies (variance explained, principal angle to the optical reference's) for k = "
              + ", ".join(map(str, ks)))
        for r in syn:
            print(f"  {r['algorithm']:<10}" + "".join(f"{c:>20}" for c in r["cells"]))
    for p in written:
        print(f"written: {p}")
    for e in study["excluded"]:
        print(f"handbench: excluded {e['session']}: {e['reason']}", file=sys.stderr)
    return 3 if study["excluded"] else 0  # 3: the report was made without the sessions listed


def _parse_grid(items: list[str], filters) -> dict[str, dict[str, list[float]]]:
    """``FILTER.GAIN=v1,v2,…`` → ``{filter: {gain: [values]}}`` (replacing that filter's grid)."""
    grids: dict[str, dict[str, list[float]]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        name, dot, gain = key.partition(".")
        if not sep or not dot or name not in filters:
            raise ValueError(f"--grid expects FILTER.GAIN=v1,v2,… for one of {', '.join(filters)}, got {item!r}")
        try:
            grids.setdefault(name, {})[gain] = [float(v) for v in values.split(",") if v.strip()]
        except ValueError:
            raise ValueError(f"--grid {key}: expected numbers separated by commas, got {values!r}") from None
    return grids


def _cmd_optimise(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from handbench.executor import make_executor
    from handbench.io.session import SessionError
    from handbench.optimise import optimise_study
    from handbench.report.tuning_html import write_tuning_html, write_tuning_json

    filters = args.filters or list(PAPER_FILTERS)
    grids = _parse_grid(args.grid or [], filters)
    executor = make_executor(args.scheduler, args.workers)
    bars: dict[str, tqdm] = {}

    def progress(stage: str, k: int, n: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=n, desc=stage, unit="task", file=sys.stderr, disable=None)
        bar.n = k
        bar.refresh()
        if k >= n:
            bar.close()

    try:
        result = optimise_study(args.studies, filters, objective=args.objective, weight=args.weight, grids=grids,
                                method=args.method, executor=executor, progress=progress)
    except SessionError as e:
        return _print_session_error("study", e)
    finally:
        executor.close()
        for b in bars.values():
            b.close()
    print(f"gain optimisation — {len(result['subjects'])} subjects, objective {args.objective}, on {result['executor']}")
    print(f"{'filter':<10}{'paper':>10}{'tuned':>10}{'CV':>10}   tuned gains")
    for f, r in result["filters"].items():
        gains = ", ".join(f"{k}={v:.4g}" for k, v in r["in_sample"]["params"].items())
        print(f"{f:<10}{r['paper']['error_deg']:>10.3f}{r['in_sample']['error_deg']:>10.3f}{r['cv']['error_deg']:>10.3f}   {gains}")
    print(f"written: {write_tuning_html(result, args.out)}")
    if args.json:
        print(f"written: {write_tuning_json(result, args.json)}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from handbench.export.collect import check_filters
    from handbench.export.files import check_out_dir
    from handbench.exporting import export_session, export_steps, export_study
    from handbench.io.session import SessionError
    from handbench.study import find_sessions

    filters = list(check_filters(args.filters))
    overrides = parse_dotted_overrides(args.set or [], filters)
    src = Path(args.source)
    if not src.exists():
        raise ValueError(f"{src}: no such session or study folder")
    check_out_dir(args.out, force=args.force)  # before the work
    if (src / "session.json").is_file() or src.is_file():
        from handbench.pipeline import Evaluator

        try:
            ev = Evaluator(src, method=args.method)
        except SessionError as e:
            return _print_session_error(args.source, e)
        n_rec = len(args.recording) if args.recording else None
        if n_rec is None:
            from handbench.export.collect import default_recordings

            n_rec = len(default_recordings(ev.session))
        with tqdm(total=export_steps(n_rec, len(filters), args.format), desc=f"exporting {args.format}", unit="step",
                  file=sys.stderr, disable=None) as bar:
            files = export_session(src, args.out, args.format, recordings=args.recording, filters=filters,
                                   overrides=overrides, method=args.method, force=args.force, evaluator=ev,
                                   progress=lambda _s: bar.update(1))
        print(f"written: {len(files)} files in {args.out}")
        return 0
    if args.recording:
        raise ValueError("--recording picks recordings of one session; a study exports each session's measured recordings")
    sessions = find_sessions([src])
    with tqdm(total=len(sessions), desc=f"exporting {args.format}", unit="session", file=sys.stderr, disable=None) as bar:
        res = export_study([src], args.out, args.format, filters=filters, overrides=overrides, method=args.method,
                           force=args.force, progress=lambda step: bar.set_postfix_str(step[:40]),
                           on_session=lambda _s: bar.update(1))
    n = sum(len(v) for v in res["written"].values())
    print(f"written: {n} files for {len(res['written'])} session(s) in {args.out}")
    for e in res["excluded"]:
        print(f"handbench: excluded {e['session']}: {e['reason']}", file=sys.stderr)
    return 3 if res["excluded"] else 0


def _cmd_serve(args: argparse.Namespace) -> int:
    from handbench.api.app import FRONTEND_DIST, create_app
    from handbench.api.serving import serve
    from handbench.api.settings import Settings

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port), ("data_dir", args.data_dir)) if v is not None}
    settings = Settings(**overrides)
    app = create_app(settings)
    dist = settings.frontend_dir or FRONTEND_DIST
    where = f"http://{settings.host}:{settings.port}/"
    if (dist / "index.html").is_file():
        print(f"handbench {__version__}: the dashboard is at {where}  (data in {settings.data_dir})", flush=True)
    else:
        print(f"handbench {__version__}: API at {where}api/ (data in {settings.data_dir}); the dashboard is not "
              f"built — run scripts/setup", flush=True)
    if settings.access_token:
        print(f"  access token set: open {where}?token=…", flush=True)
    serve(app, settings)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="handbench", description="IMU glove hand-pose workbench")
    parser.add_argument("--version", action="version", version=f"handbench {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("broad", help="run one filter over BROAD trials and print the benchmark's RMSE",
                       description="Run one orientation filter over BROAD trials (HDF5 or .mat) exactly "
                                   "as the benchmark does and print total/heading/inclination RMSE (deg).")
    p.add_argument("files", nargs="+", metavar="FILE", help="BROAD trial files (.hdf5 or .mat)")
    p.add_argument("--filter", required=True, choices=sorted(FILTERS), help="orientation filter")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a parameter of the filter (repeatable), e.g. --set beta=0.12")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=_cmd_broad)

    p = sub.add_parser("simulate", help="write simulated glove + VICON sessions with truth files",
                       description="Simulate subjects following Kieliba et al.'s protocol and write one "
                                   "session folder per subject (with truth/ inside).  Deterministic for a seed.")
    p.add_argument("--subjects", type=int, default=8, help="number of subjects (default 8)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--first-subject", type=int, default=1, metavar="N",
                   help="the first subject's number: ids SN, SN+1, … (default 1; pick another so that a second "
                        "study's subjects do not clash with the sample's S01 or a first study's)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--protocol", choices=["full", "short"], default="full")
    p.add_argument("--format", choices=["parquet", "csv"], default="parquet", help="glove file format")
    p.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
    p.add_argument("--gyro-bias-rw", type=float, default=0.005, metavar="DEG",
                   help="gyro-bias random walk in °/s/√s (default 0.005, MPU-9150-like)")
    p.add_argument("--realism", choices=["ideal", "paper"], default="ideal",
                   help="simulator profile: ideal (default) or paper (skin motion, marker offsets, imperfect "
                        "calibration postures, palm arch, gyro-bias change, lab magnetic field, packet loss, "
                        "timestamp jitter, occlusions, VICON noise; handbench.simulate.realism)")
    p.add_argument("--without", metavar="EFFECTS", default=None,
                   help="comma-separated realism effects to turn off, e.g. skin_motion,packet_loss "
                        "(" + ", ".join(REALISM_EFFECTS) + ")")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("check", help="validate a session (folder or .zip) and summarise it",
                       description="Validate a session and print its recordings, durations, sensors, "
                                   "rates and marker gaps; exit 1 with the list of problems if invalid.")
    p.add_argument("session", metavar="SESSION", help="session folder or .zip")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("import", help="import a glove's own recordings (CSV/TSV, C3D analog channels) as a session",
                       description="Convert a folder of a glove's recordings — one sub-folder per recording with one file "
                                   "per sensor or one wide file, or one wide file per recording; CSV, TSV or C3D analog "
                                   "channels; any column names and units — into a handbench session, then check it.  "
                                   "The mapping (columns → sensor, quantity, axis, unit; the clock) comes from a JSON "
                                   "file or is detected; docs/bring-your-own-glove.md has the format.")
    p.add_argument("source", metavar="SRC", help="the folder of recordings")
    p.add_argument("--mapping", metavar="FILE", help="the mapping (JSON) saved from an earlier import")
    p.add_argument("--detect", action="store_true",
                   help="propose the mapping from the column and file names (and the values' magnitudes for units "
                        "not written in the names); refused with the list of what is left open")
    p.add_argument("--out", required=True, metavar="SESSION_DIR", help="the session folder to write (new or empty)")
    p.add_argument("--hand-length", required=True, type=float, metavar="M",
                   help="the subject's hand length in metres (wrist crease to middle fingertip, 0.10–0.30)")
    p.add_argument("--subject", default=None, help="the subject's id (default: the source folder's name)")
    p.add_argument("--kind", action="append", metavar="RECORDING=KIND",
                   help="a recording's kind where its name does not say it (repeatable), e.g. trial3=static_grasps")
    p.add_argument("--save-mapping", metavar="FILE", help="write the mapping used (with the kinds) as JSON")
    p.set_defaults(func=_cmd_import)

    p = sub.add_parser("calibrate", help="fit the session's sensor, magnetometer and anatomical calibration",
                       description="Fit the calibration from the session's calibration recordings, store it as "
                                   "calibration.json in the session folder and print the parameters and their "
                                   "quality figures.")
    p.add_argument("session", metavar="SESSION", help="session folder (or .zip: printed, not stored)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_calibrate)

    p = sub.add_parser("evaluate", help="run the filters over a session and compute the paper's metrics",
                       description="Calibrate (or reuse the stored calibration), run the filters, compute joint "
                                   "angles, the optical reference, the synchronisation and every Table II metric.")
    p.add_argument("session", metavar="SESSION", help="session folder or .zip")
    p.add_argument("--filters", nargs="+", choices=sorted(FILTERS), metavar="FILTER",
                   help=f"filters to evaluate (default: {' '.join(PAPER_FILTERS)})")
    p.add_argument("--set", action="append", metavar="FILTER.NAME=VALUE",
                   help=f"override a gain, e.g. --set {gain_example()} (repeatable)")
    p.add_argument("--method", choices=list(METHODS), default="anatomical",
                   help="IMU joint angles: anatomical (default: the fingers' flexion from the segments' tilts, "
                        "free of heading drift; abduction and thumb from the relative rotation), relative (every "
                        "DoF from the relative rotation), the paper's roll differences (flexion only), or opensense "
                        "(OpenSim's IMU placement and inverse kinematics on the hand model: pip install -e "
                        "'backend[opensim]'; ≈ 100× the cost, docs/science.md)")
    p.add_argument("--json", metavar="OUT", help="write every metric, the angle traces and the provenance to OUT")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("report", help="evaluate a study and write the comparison report (HTML, PDF, CSV)",
                       description="Evaluate every session of a study (folders of sessions or sessions), compute "
                                   "the statistics of every Table II metric and write the report.")
    p.add_argument("studies", nargs="+", metavar="STUDY_DIR", help="a folder of sessions, or sessions")
    p.add_argument("--out", default="report.html", help="self-contained HTML report (default report.html)")
    p.add_argument("--pdf", metavar="FILE", help="also write a PDF")
    p.add_argument("--csv", metavar="DIR", help="also write CSV files and study.json with every number")
    p.add_argument("--replay", action="store_true",
                   help="embed a 3D replay of the first subject's circular pointing (viser; adds ≈ 2 MB)")
    p.add_argument("--filters", nargs="+", choices=sorted(FILTERS), metavar="FILTER")
    p.add_argument("--set", action="append", metavar="FILTER.NAME=VALUE")
    p.add_argument("--method", choices=list(METHODS), default="anatomical")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("optimise", aliases=["tune"], help="optimise each filter's gains for a study, with cross-validation",
                       description="Grid + local refinement of each filter's gains minimising the chosen error, "
                                   "leave-one-subject-out cross-validation, and Table II at the tuned gains beside "
                                   "the paper's.  Runs on local processes, or on a Dask cluster (--scheduler).")
    p.add_argument("studies", nargs="+", metavar="STUDY_DIR", help="a folder of sessions, or sessions")
    p.add_argument("--objective", choices=["static_dof", "pointing_rmse", "mix"], default="static_dof")
    p.add_argument("--weight", type=float, default=0.5, help="mix: weight of the static error (default 0.5)")
    p.add_argument("--filters", nargs="+", choices=sorted(FILTERS), metavar="FILTER")
    p.add_argument("--grid", action="append", metavar="FILTER.GAIN=v1,v2,…",
                   help=f"replace a filter's grid (give every gain to tune), e.g. {gain_example(grid=True)}")
    p.add_argument("--method", choices=list(METHODS), default="anatomical")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a Dask scheduler (default: local processes; "
                                                                 "also HANDBENCH_SCHEDULER)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--out", default="tuning.html", help="the HTML report (default tuning.html)")
    p.add_argument("--json", metavar="FILE", help="also write every number as JSON")
    p.set_defaults(func=_cmd_optimise)

    from handbench.export import FORMATS

    p = sub.add_parser("export", help="export joint angles (and orientations) as CSV, OpenSim .mot/.osim, .sto or C3D",
                       description="Export every algorithm's and the optical reference's joint angles of a session (or "
                                   "of each session of a study) for other tools: " +
                                   "; ".join(f"{k}: {v}" for k, v in FORMATS.items()) + ".  docs/formats.md has the details.")
    p.add_argument("source", metavar="SESSION|STUDY", help="a session folder (or .zip), or a folder of sessions")
    p.add_argument("--format", required=True, choices=list(FORMATS), help="what to write")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created; must be empty unless --force)")
    p.add_argument("--recording", action="append", metavar="ID",
                   help="a recording to export (repeatable; default: the measured ones — repeatability, static grasps, "
                        "pointing)")
    p.add_argument("--filters", nargs="+", choices=sorted(FILTERS), metavar="FILTER",
                   help="filters to export (default: every registered filter)")
    p.add_argument("--set", action="append", metavar="FILTER.NAME=VALUE", help="override a gain (repeatable)")
    p.add_argument("--method", choices=list(METHODS), default="anatomical", help="IMU joint angles' method")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that is not empty (files of the same names are replaced)")
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser("serve", help="run the service (FastAPI under uvicorn, one worker)",
                       description="Run the HTTP service.  Settings also come from the environment "
                                   "(HANDBENCH_DATA_DIR, HANDBENCH_ACCESS_TOKEN, HANDBENCH_CORS_ORIGIN, …).")
    p.add_argument("--host", default=None, help="address to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default 8000)")
    p.add_argument("--data-dir", default=None, help="where sessions, results and the database live")
    p.set_defaults(func=_cmd_serve)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"handbench: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover - python -m handbench.cli (the console script: handbench.__main__)
    from handbench._process import exit_with

    exit_with(main())
