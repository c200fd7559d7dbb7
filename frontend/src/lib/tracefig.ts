// One filter's joint-angle plot: its angle(s) against VICON on top, the error on its own axis
// below (a real zero line, round ticks), the run's trace faintly behind a tuned one, the
// recording's events and the glove's gaps on the time axis.  Pure: data in, plotly figure out.
import { dofLabel } from "./dofs";
import type { Figure } from "./figures";
import { errorSeries } from "./traces";

export interface Series {
  t: Float64Array;
  dofs: string[];
  imu: Float32Array[];
  opticalDofs: string[];
  optical: Float32Array[];
}

export interface Segment {
  name: string;
  start_s: number;
  end_s: number;
  label?: string | null;
  trial?: number | null;
}

/** The smallest 1, 2 or 5 × 10^k ≥ x (x > 0). */
export function niceCeil(x: number): number {
  if (!(x > 0) || !Number.isFinite(x)) return 1;
  const p = 10 ** Math.floor(Math.log10(x));
  for (const m of [1, 2, 5, 10]) if (m * p >= x * (1 - 1e-12)) return m * p;
  return 10 * p;
}

/** A range covering [lo, hi] on round ticks: [floor, ceil] to a 1-2-5 step giving ≤ ~7 ticks. */
export function niceRange(lo: number, hi: number): { range: [number, number]; dtick: number } {
  if (!Number.isFinite(lo) || !Number.isFinite(hi)) return { range: [-1, 1], dtick: 1 };
  if (hi - lo < 1e-9) {
    lo -= 1;
    hi += 1;
  }
  const dtick = niceCeil((hi - lo) / 6);
  return { range: [Math.floor(lo / dtick) * dtick, Math.ceil(hi / dtick) * dtick], dtick };
}

/** Finite min and max over some arrays (NaN skipped); [NaN, NaN] when none. */
export function extent(arrays: ArrayLike<number>[]): [number, number] {
  let lo = Infinity;
  let hi = -Infinity;
  for (const a of arrays) {
    for (let i = 0; i < a.length; i++) {
      const v = a[i];
      if (Number.isFinite(v)) {
        if (v < lo) lo = v;
        if (v > hi) hi = v;
      }
    }
  }
  return lo <= hi ? [lo, hi] : [NaN, NaN];
}

const DASHES = ["solid", "dot", "dashdot", "longdash"];
const axisKey = (i: number) => (i === 0 ? "yaxis" : `yaxis${i + 1}`);
const axisRef = (i: number) => (i === 0 ? "y" : `y${i + 1}`);

export interface TraceFigureInput {
  label: string;
  color: string;
  dofs: string[];
  shown: Series;
  /** The run's series, drawn faintly behind `shown` when the gains were tuned. */
  base?: Series | null;
  /** Shared angle range (every filter's plot on the same axis), else from this plot's data. */
  yRange?: [number, number] | null;
  gaps?: number[][];
  segments?: Segment[];
}

/** The figure and each shown DoF's RMSE against VICON (NaN where VICON did not see it). */
export function traceFigure(o: TraceFigureInput): { fig: Figure; rmse: number[] } {
  const n = o.dofs.length;
  const measured = o.dofs.some((d) => o.shown.opticalDofs.includes(d)); // an error row only against VICON
  const errH = measured ? (n === 1 ? 0.28 : 0.2) : 0; // the error row's share of the height
  const gap = 0.06;
  const rowH = (1 - errH - gap * (measured ? n : n - 1)) / Math.max(1, n);
  const data: object[] = [];
  const layout: Record<string, unknown> = {};
  const rmse: number[] = [];
  const errors: Float64Array[] = [];
  const x = o.shown.t;
  o.dofs.forEach((dof, i) => {
    const top = 1 - i * (rowH + gap);
    const ax = axisRef(i);
    const j = o.shown.dofs.indexOf(dof);
    const k = o.shown.opticalDofs.indexOf(dof);
    const y = o.shown.imu[j] ?? new Float32Array(0);
    const name = n === 1 ? o.label : `${o.label} ${dof}`;
    if (k >= 0) {
      data.push({ type: "scatter", mode: "lines", name: n === 1 ? "VICON" : `VICON ${dof}`, x, y: o.shown.optical[k], yaxis: ax,
        line: { color: "#000", dash: "dash", width: 1 }, legendgroup: "vicon", showlegend: i === 0 });
    }
    const bj = o.base ? o.base.dofs.indexOf(dof) : -1;
    if (o.base && bj >= 0) {
      data.push({ type: "scatter", mode: "lines", name: "at the run's gains", x: o.base.t, y: o.base.imu[bj], yaxis: ax,
        line: { color: o.color, width: 1.5 }, opacity: 0.3, hoverinfo: "skip", legendgroup: "base", showlegend: i === 0 });
    }
    data.push({ type: "scatter", mode: "lines", name, x, y, yaxis: ax, meta: "imu", line: { color: o.color, width: 1.5 },
      legendgroup: "imu", showlegend: i === 0 });
    const lim = o.yRange ?? extent([y, ...(k >= 0 ? [o.shown.optical[k]] : [])]);
    const nr = niceRange(lim[0], lim[1]);
    layout[axisKey(i)] = {
      domain: [Math.max(0, top - rowH), top], anchor: "x", range: nr.range, dtick: nr.dtick,
      title: { text: n === 1 ? "angle (°)" : jointShort(dof), font: { size: 11 } }, zeroline: false,
    };
    if (k >= 0) {
      const { err, rmse: r } = errorSeries(y, o.shown.optical[k]);
      errors.push(err);
      rmse.push(r);
      data.push({ type: "scatter", mode: "lines", name: n === 1 ? "error" : `error ${dof}`, x, y: err, yaxis: axisRef(n),
        line: { color: "#777", width: 1, dash: DASHES[i % DASHES.length] }, legendgroup: "error", showlegend: i === 0 });
    } else rmse.push(NaN);
  });
  if (measured) {
    const [elo, ehi] = extent(errors);
    const emax = niceCeil(Math.max(Math.abs(elo), Math.abs(ehi), 1e-9) || 1);
    layout[axisKey(n)] = {
      domain: [0, errH], anchor: "x", range: [-emax, emax], dtick: emax / 2, zeroline: true, zerolinecolor: "#444",
      zerolinewidth: 1, title: { text: "error (°)", font: { size: 11 } },
    };
  }
  layout.xaxis = { title: { text: "time (s)" }, anchor: axisRef(measured ? n : n - 1), domain: [0, 1] };
  const angleBottom = 1 - n * rowH - (n - 1) * gap;
  const shapes: object[] = (o.gaps ?? []).map(([x0, x1]) => ({
    type: "rect", xref: "x", yref: "paper", x0, x1, y0: 0, y1: 1, fillcolor: "#f4b400", opacity: 0.25, line: { width: 0 },
  }));
  const annotations: object[] = [];
  (o.segments ?? []).forEach((s, i) => {
    shapes.push({ type: "rect", xref: "x", yref: "paper", x0: s.start_s, x1: s.end_s, y0: angleBottom, y1: 1,
      fillcolor: i % 2 ? "#5b8def" : "#9c6ade", opacity: 0.07, line: { width: 0 }, layer: "below" });
    annotations.push({ x: (s.start_s + s.end_s) / 2, y: 1, xref: "x", yref: "paper", yanchor: "bottom", showarrow: false,
      text: segmentText(s), font: { size: 9, color: "#555" } });
  });
  return {
    fig: {
      data,
      layout: {
        ...layout, shapes, annotations,
        title: { text: `${o.label} — ${n === 1 ? dofLabel(o.dofs[0]) : `${fingerOf(o.dofs[0])} finger`}`, font: { size: 13 }, y: 0.98 },
        margin: { l: 50, r: 12, t: 42, b: 70 },
        legend: { orientation: "h", y: -0.22 },
        showlegend: true,
      },
    },
    rmse,
  };
}

function segmentText(s: Segment): string {
  const what = s.label ?? s.name;
  return s.trial !== null && s.trial !== undefined ? `${what} ${s.trial}` : what;
}

function jointShort(dof: string): string {
  return dofLabel(dof).split(" ").slice(1).join(" ").replace("flexion", "flex.").replace("abduction", "abd.") + " (°)";
}

function fingerOf(dof: string): string {
  return dofLabel(dof).split(" ")[0];
}
