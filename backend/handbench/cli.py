"""``handbench`` command line.  Thin: parse, call :mod:`handbench.pipeline`, print."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from typing import Sequence

from handbench import __version__
from handbench.filters import FILTERS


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


def _cmd_broad(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from handbench.pipeline import run_broad

    overrides = parse_overrides(args.filter, args.set or [])
    with tqdm(total=len(args.files), desc=f"{args.filter} on BROAD", unit="trial",
              file=sys.stderr, disable=None) as bar:
        result = run_broad(args.files, args.filter, overrides, progress=lambda _name: bar.update(1))
    if args.json:
        doc = {"trials": result["trials"], "mean_total_rmse_deg": result["mean_total_rmse_deg"],
               "filter": result["filter"], "params": result["params"]}
        print(json.dumps(doc, indent=2))
        return 0
    print(f"filter: {result['filter']}  params: " +
          ", ".join(f"{k}={v}" for k, v in result["params"].items()))
    print(f"{'trial':<52} {'total':>8} {'heading':>8} {'incl.':>8}   (RMSE, deg)")
    for t in result["trials"]:
        print(f"{t['name']:<52} {t['total_rmse_deg']:8.3f} {t['heading_rmse_deg']:8.3f} "
              f"{t['inclination_rmse_deg']:8.3f}")
    print(f"{'mean':<52} {result['mean_total_rmse_deg']:8.3f}")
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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"handbench: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
