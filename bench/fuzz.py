"""The fuzz suite at length (tests/test_fuzz.py runs a few dozen of each kind in CI): thousands of
byte flips over a session zip and over its C3D file, and random values at random places of the
manifest, each uploaded to the service.  Prints the answers by status and every case that broke
a rule (a 5xx, a traceback or a server path in the body, a stored session changed); exits 1 if any.

    .venv/bin/python bench/fuzz.py [--cases 2000] [--seed 0]
"""

from __future__ import annotations

import argparse
import collections
import io
import json
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_fuzz import tree, with_manifest, zip_dir  # noqa: E402
from test_session_io import make_session  # noqa: E402

from handbench.api.app import create_app  # noqa: E402
from handbench.api.settings import Settings  # noqa: E402

LEAKS = ("Traceback", "File \"", "/tmp/", "site-packages", "handbench-data")
PATHS = [("format",), ("version",), ("subject", "id"), ("subject", "hand_length_m"), ("glove", "sensors"),
         ("glove", "magnetometers"), ("glove", "gyr_rate_hz"), ("glove", "acc_rate_hz"), ("glove", "units", "gyr"),
         ("glove", "units", "mag", "full_scale"), ("recordings",), ("recordings", 0, "id"), ("recordings", 0, "kind"),
         ("recordings", 0, "glove"), ("recordings", 0, "vicon"), ("recordings", 0, "events"),
         ("recordings", 0, "events", 0, "start_s"), ("recordings", 0, "events", 0, "label")]


def random_value(rng, depth=0):
    """A random JSON value: scalars of every kind (huge, tiny, paths that climb out, long text) and,
    two levels deep at most, lists and objects of them."""
    kind = int(rng.integers(9 if depth < 2 else 7))
    if kind == 0:
        return None
    if kind == 1:
        return bool(rng.integers(2))
    if kind == 2:
        return int(rng.integers(-10**9, 10**9))
    if kind == 3:
        return float(rng.normal() * 10.0 ** int(rng.integers(-5, 300)))
    if kind == 4:
        return "".join(chr(int(c)) for c in rng.integers(1, 0x2FF, int(rng.integers(0, 20))))
    if kind == 5:
        return "../" * int(rng.integers(1, 5)) + "etc/passwd"
    if kind == 6:
        return "x" * int(rng.integers(0, 400))
    if kind == 7:
        return [random_value(rng, depth + 1) for _ in range(int(rng.integers(0, 4)))]
    return {str(i): random_value(rng, depth + 1) for i in range(int(rng.integers(0, 3)))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=2000, help="cases of each kind (default 2000)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        small = make_session(Path(tmp) / "S")
        app = create_app(Settings(data_dir=Path(tmp) / "data", import_sample=False))
        with TestClient(app, base_url="http://localhost", raise_server_exceptions=False) as c:
            assert c.post("/api/sessions?allow_duplicate=true", files={"file": ("s.zip", zip_dir(small), "application/zip")}).status_code == 201
            store = app.state.store
            before = {s["id"]: tree(store.session_dir(s["id"])) for s in store.sessions()}
            good = zip_dir(small)
            c3d = (small / "vicon/rest.c3d").read_bytes()
            man = json.loads((small / "session.json").read_text())
            statuses: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
            broken: list[str] = []

            def case(kind: str, data: bytes, what: str) -> None:
                r = c.post("/api/sessions?allow_duplicate=true", files={"file": ("f.zip", data, "application/zip")})
                statuses[kind][r.status_code] += 1
                if r.status_code >= 500 or any(x in r.text for x in LEAKS):
                    broken.append(f"{kind} {what}: {r.status_code} {r.text[:200]}")
                if r.status_code == 201:
                    sid = r.json()["id"]
                    t = c.post(f"/api/sessions/{sid}/retune", json={"filter": "madgwick", "recording": "rest"})
                    if t.status_code >= 500:
                        broken.append(f"{kind} {what}: tune {t.status_code} {t.text[:200]}")
                    c.delete(f"/api/sessions/{sid}")

            for _ in tqdm(range(args.cases), desc="zip byte flips"):
                off = int(rng.integers(len(good)))
                b = bytearray(good)
                b[off] ^= 1 << int(rng.integers(8))
                case("zip", bytes(b), f"offset {off}")
            for _ in tqdm(range(args.cases), desc="C3D byte flips"):
                off = int(rng.integers(len(c3d)))
                b = bytearray(c3d)
                b[off] ^= 1 << int(rng.integers(8))
                buf = io.BytesIO()
                with zipfile.ZipFile(buf, "w") as z:
                    z.writestr("S/session.json", json.dumps(man))
                    z.write(small / "glove/rest.csv", "S/glove/rest.csv")
                    z.writestr("S/vicon/rest.c3d", bytes(b))
                case("c3d", buf.getvalue(), f"offset {off}")
            for _ in tqdm(range(args.cases), desc="manifest values"):
                m = json.loads(json.dumps(man))
                path = PATHS[int(rng.integers(len(PATHS)))]
                node = m
                for k in path[:-1]:
                    node = node[k]
                value = random_value(rng)
                node[path[-1]] = value
                case("manifest", with_manifest(small, json.dumps(m)), f"{'.'.join(map(str, path))} = {str(value)[:60]}")
            after = {s["id"]: tree(store.session_dir(s["id"])) for s in store.sessions()}
            if after != before:
                broken.append("the stored session changed")
            assert c.get("/api/health").status_code == 200
    for kind, counts in statuses.items():
        print(f"{kind:9s} " + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())))
    print(f"{len(broken)} case(s) broke a rule")
    for b in broken[:50]:
        print("  " + b)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
