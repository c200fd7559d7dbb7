"""A glove's rows as a wireless logger writes them — packets dropped, duplicated, out of order,
timestamps jittered — placed on the recording's nominal time grid.

The grid's spacing is the stream's own (the mean of the inter-row intervals within ±40 % of the
nominal one: jitter averages out, drops and duplicates are left out); each row's instant is the
one before plus its interval in samples, rounded; the line through the instants and timestamps is
the grid.  Two rows on one instant are a duplicate: the first is
kept.  Instants without a row are missing; the loader leaves them NaN (acc/mag: the filters skip
that correction) or, for the gyroscope, which the filters must integrate, bridges them linearly.
Everything done is counted in :class:`StreamReport`, which ``handbench check`` and the service show.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Placement", "StreamReport", "place_on_grid", "missing_runs"]

#: a recording whose timestamps span more than this many times its rows is not a stream with gaps
MAX_SPAN_PER_ROW = 4.0


@dataclass
class StreamReport:
    """What the loader found and did, per recording (counts of rows and of grid samples)."""
    rows: int = 0
    without_timestamp: int = 0
    out_of_order: int = 0
    duplicates: int = 0
    max_jitter_ms: float = 0.0
    samples: int = 0
    missing_samples: int = 0
    gaps: int = 0
    longest_gap_s: float = 0.0
    gap_intervals_s: list[tuple[float, float]] = field(default_factory=list)  # the first 50, glove time
    gyr_bridged: dict[str, int] = field(default_factory=dict)  # per sensor: gyro samples interpolated
    acc_missing: dict[str, int] = field(default_factory=dict)  # per sensor: acc samples NaN
    mag_missing: dict[str, int] = field(default_factory=dict)
    stray_acc_rows: int = 0  # acc/mag values off their rows (dropped)

    @property
    def clean(self) -> bool:
        return not (self.without_timestamp or self.out_of_order or self.duplicates or self.missing_samples
                    or any(self.gyr_bridged.values()) or any(self.acc_missing.values())
                    or any(self.mag_missing.values()) or self.stray_acc_rows)

    def summary(self) -> str:
        """One line for ``check``: what is imperfect."""
        parts = []
        if self.missing_samples:
            parts.append(f"{self.missing_samples} of {self.samples} samples missing in {self.gaps} gap(s), longest "
                         f"{self.longest_gap_s:.3f} s")
        for what, n in (("rows without a timestamp", self.without_timestamp), ("rows out of order", self.out_of_order),
                        ("duplicated rows dropped", self.duplicates), ("acc/mag values off their rows dropped",
                                                                      self.stray_acc_rows)):
            if n:
                parts.append(f"{n} {what}")
        if self.max_jitter_ms >= 0.05:
            parts.append(f"timestamp jitter up to {self.max_jitter_ms:.2f} ms")
        for what, d in (("gyro samples bridged", self.gyr_bridged), ("acc samples NaN", self.acc_missing),
                        ("mag samples NaN", self.mag_missing)):
            bad = {s: n for s, n in d.items() if n}
            if bad:
                parts.append(f"{what}: " + ", ".join(f"{s} {n}" for s, n in sorted(bad.items())))
        return "; ".join(parts)


@dataclass(frozen=True)
class Placement:
    rows: np.ndarray  # (R,) the table rows used, in time order
    index: np.ndarray  # (R,) each one's grid instant
    t0_s: float
    spacing_s: float
    n: int


def place_on_grid(t_raw: np.ndarray, rate_hz: float, report: StreamReport) -> Placement | str:
    """The rows' grid instants (see the module docstring), or why the timestamps cannot be a stream
    at ``rate_hz`` (a message)."""
    t_raw = np.asarray(t_raw, dtype=np.float64)
    report.rows = int(t_raw.size)
    ok = np.flatnonzero(np.isfinite(t_raw))
    report.without_timestamp = int(t_raw.size - ok.size)
    if ok.size < 2:
        return "fewer than two rows with a timestamp"
    order = ok[np.argsort(t_raw[ok], kind="stable")]
    report.out_of_order = int(np.count_nonzero(np.diff(order) < 0))
    t = t_raw[order]
    dt = np.diff(t)
    nominal = 1.0 / rate_hz
    pos = dt[dt > 0]
    if pos.size == 0:
        return "every row has the same timestamp"
    # the stream's spacing: the intervals near the nominal one (a drop doubles an interval, a
    # duplicate zeroes it, jitter spreads them: their mean is the clock's)
    near = dt[np.abs(dt - nominal) <= 0.4 * nominal]
    rate = 1.0 / float(np.mean(near)) if near.size >= 0.5 * pos.size else 1.0 / float(np.median(pos))
    if abs(rate - rate_hz) > 0.01 * rate_hz:
        return f"sampled at {rate:.2f} Hz, but the manifest says gyr_rate_hz = {rate_hz:g}"
    # each row's instant counted from the one before (an interval's jitter is a fraction of a
    # sample, so its rounding is exact however long the recording — rounding the time since the
    # start would not be: a spacing off by 1e-6 is a sample off after 10⁶ rows), then the line
    # through (instant, time) is the grid the jittered stamps scatter around
    spacing = 1.0 / rate
    span = (t[-1] - t[0]) / spacing
    if not span <= MAX_SPAN_PER_ROW * ok.size + 10:
        return (f"the timestamps span {span:.3g} samples at {rate_hz:g} Hz but the table has {ok.size} rows: "
                f"a clock jump, not dropped packets")
    index = np.r_[0, np.cumsum(np.rint(dt / spacing))].astype(np.int64)
    t0 = float(t[0])
    if index[-1] > 0:
        spacing, t0 = (float(v) for v in np.polyfit(index, t, 1))
    n = int(index[-1]) + 1
    first = np.r_[True, np.diff(index) > 0]  # sorted: a repeat of the instant before is a duplicate
    report.duplicates = int(np.count_nonzero(~first))
    order, index, t = order[first], index[first], t[first]
    report.max_jitter_ms = float(np.max(np.abs(t - (t0 + index * spacing)))) * 1e3
    report.samples = n
    report.missing_samples = n - int(index.size)
    return Placement(rows=order, index=index, t0_s=float(t0), spacing_s=float(spacing), n=n)


def missing_runs(present: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` grid index ranges (stop exclusive) where ``present`` is False."""
    d = np.diff(np.r_[0, (~present).astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))
