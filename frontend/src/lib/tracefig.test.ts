import { describe, expect, it } from "vitest";
import { chosenDofs, dofGroups, dofLabel } from "./dofs";
import { extent, niceCeil, niceRange, traceFigure, type Series } from "./tracefig";

const series = (imu: number[][], optical: number[][], dofs: string[], opticalDofs: string[]): Series => ({
  t: Float64Array.from(imu[0].map((_, i) => i * 0.05)),
  dofs, imu: imu.map((r) => Float32Array.from(r)), opticalDofs, optical: optical.map((r) => Float32Array.from(r)),
});

describe("DoF names and the picker", () => {
  it("names DoFs as a researcher reads them", () => {
    expect(dofLabel("I_MCP_flex")).toBe("Index MCP flexion");
    expect(dofLabel("L_MCP_abd")).toBe("Little MCP abduction");
    expect(dofLabel("M_PIP")).toBe("Middle PIP flexion");
    expect(dofLabel("T_CMC_abd")).toBe("Thumb CMC abduction");
    expect(dofLabel("T_IP")).toBe("Thumb IP flexion");
    expect(dofLabel("wrist_yaw")).toBe("wrist_yaw");
  });
  it("groups by finger, with the whole finger first", () => {
    const dofs = ["I_MCP_flex", "I_MCP_abd", "I_PIP", "I_DIP", "T_CMC_flex", "T_IP"];
    const g = dofGroups(dofs);
    expect(g.map((x) => x.label)).toEqual(["Index", "Thumb"]);
    expect(g[0].options.map((o) => o.value)).toEqual(["finger:I", "I_MCP_flex", "I_MCP_abd", "I_PIP", "I_DIP"]);
    expect(g[0].options[0].label).toBe("Index: whole finger (4 DoFs)");
    expect(chosenDofs("finger:I", dofs)).toEqual(["I_MCP_flex", "I_MCP_abd", "I_PIP", "I_DIP"]);
    expect(chosenDofs("T_IP", dofs)).toEqual(["T_IP"]);
    expect(chosenDofs("X_Y", dofs)).toEqual([]);
  });
});

describe("round axes", () => {
  it("rounds up to 1-2-5 steps", () => {
    expect([0.7, 1, 1.3, 2.1, 4.9, 7, 10, 0.013].map(niceCeil)).toEqual([1, 1, 2, 5, 5, 10, 10, 0.02]);
  });
  it("covers the data on round ticks", () => {
    expect(niceRange(-3.2, 41)).toEqual({ range: [-10, 50], dtick: 10 });
    expect(niceRange(5, 5)).toEqual({ range: [4, 6], dtick: 0.5 });
    expect(niceRange(-20, 90)).toEqual({ range: [-20, 100], dtick: 20 });
  });
  it("skips NaN in the extent", () => {
    expect(extent([[1, NaN, -2], Float32Array.from([NaN, 7])])).toEqual([-2, 7]);
    expect(extent([[NaN]]).every(Number.isNaN)).toBe(true);
  });
});

describe("one filter's plot", () => {
  const shown = series([[10, 20, 30, 40], [1, 2, 3, 4]], [[12, 18, NaN, 41]], ["I_MCP_flex", "I_PIP"], ["I_MCP_flex"]);
  it("puts angle, VICON and error on separate axes with a symmetric error axis and its zero line", () => {
    const { fig, rmse } = traceFigure({ label: "Madgwick", color: "#f00", dofs: ["I_MCP_flex"], shown });
    const d = fig.data as { name: string; yaxis: string; y: ArrayLike<number> }[];
    expect(d.map((t) => [t.name, t.yaxis])).toEqual([["VICON", "y"], ["Madgwick", "y"], ["error", "y2"]]);
    expect(Array.from(d[2].y)).toEqual([-2, 2, NaN, -1]);
    expect(rmse[0]).toBeCloseTo(Math.sqrt((4 + 4 + 1) / 3), 12);
    const l = fig.layout as Record<string, { range: number[]; zeroline: boolean; dtick: number }>;
    expect(l.yaxis2.range).toEqual([-2, 2]);
    expect(l.yaxis2.dtick).toBe(1);
    expect(l.yaxis2.zeroline).toBe(true);
    expect(l.yaxis.range).toEqual([10, 50]);
  });
  it("uses the shared angle range and draws the run's trace faintly behind a tuned one", () => {
    const base = series([[11, 21, 31, 41], [1, 2, 3, 4]], [[12, 18, NaN, 41]], ["I_MCP_flex", "I_PIP"], ["I_MCP_flex"]);
    const { fig } = traceFigure({ label: "EKF", color: "#00f", dofs: ["I_MCP_flex"], shown, base, yRange: [-20, 90] });
    const d = fig.data as { name: string; opacity?: number }[];
    expect(d.map((t) => t.name)).toEqual(["VICON", "at the run's gains", "EKF", "error"]);
    expect(d[1].opacity).toBe(0.3);
    expect((fig.layout as Record<string, { range: number[] }>).yaxis.range).toEqual([-20, 100]);
  });
  it("has no error row where VICON did not record", () => {
    const noVicon = series([[10, 20, 30, 40]], [], ["I_MCP_flex"], []);
    const { fig, rmse } = traceFigure({ label: "EKF", color: "#00f", dofs: ["I_MCP_flex"], shown: noVicon });
    const l = fig.layout as Record<string, { domain?: number[]; anchor?: string } | undefined>;
    expect((fig.data as { yaxis: string }[]).map((t) => t.yaxis)).toEqual(["y"]);
    expect(l.yaxis2).toBeUndefined();
    expect(l.yaxis!.domain).toEqual([0, 1]);
    expect(l.xaxis!.anchor).toBe("y");
    expect(rmse[0]).toBeNaN();
  });
  it("shows a whole finger as one row per DoF above one error row; a DoF VICON did not see has no error", () => {
    const { fig, rmse } = traceFigure({ label: "VQF", color: "#0a0", dofs: ["I_MCP_flex", "I_PIP"], shown,
      segments: [{ name: "grasp", label: "G3", trial: 2, start_s: 0.05, end_s: 0.1 }], gaps: [[0.1, 0.12]] });
    const d = fig.data as { yaxis: string }[];
    expect(d.map((t) => t.yaxis)).toEqual(["y", "y", "y3", "y2"]);
    expect(rmse[1]).toBeNaN();
    const l = fig.layout as { shapes: { fillcolor: string }[]; annotations: { text: string }[]; xaxis: { anchor: string } };
    expect(l.xaxis.anchor).toBe("y3");
    expect(l.shapes.length).toBe(2);
    expect(l.annotations.map((a) => a.text)).toEqual(["G3 2"]);
  });
});
