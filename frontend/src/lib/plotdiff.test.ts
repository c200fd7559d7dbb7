import { describe, expect, it } from "vitest";
import { onFixedAxes, redrawFor, sameValue, snapshot } from "./plotdiff";

const layout = () => ({ xaxis: { title: { text: "time (s)" } }, yaxis: { range: [-10, 90], dtick: 20 }, shapes: [{ x0: 1, x1: 2 }] });
const trace = (y: number[], color = "#1f77b4") => ({ type: "scatter", x: new Float64Array([0, 0.5, 1]), y: new Float32Array(y), line: { color } });

describe("sameValue", () => {
  it("compares typed arrays by value, NaN equal to NaN, and objects deeply", () => {
    expect(sameValue(new Float32Array([1, NaN]), new Float32Array([1, NaN]))).toBe(true);
    expect(sameValue(new Float32Array([1, 2]), new Float32Array([1, 3]))).toBe(false);
    expect(sameValue(new Float32Array([1, 2]), [1, 2])).toBe(false); // a typed array is not a list
    expect(sameValue({ a: [1, { b: "x" }] }, { a: [1, { b: "x" }] })).toBe(true);
    expect(sameValue({ a: 1 }, { a: 1, b: undefined })).toBe(false);
    expect(sameValue(NaN, NaN)).toBe(true);
  });
});

describe("redrawFor", () => {
  it("restyles only the traces whose y changed when nothing else did", () => {
    const drawn = { data: [trace([1, 2, 3]), trace([4, 5, 6], "#000")], layout: layout() };
    const next = { data: [trace([1, 2, 3]), trace([4, 5, 7], "#000")], layout: layout() }; // new objects, same values
    const r = redrawFor(drawn, next);
    expect(r.kind).toBe("restyle");
    if (r.kind !== "restyle") return;
    expect(r.traces).toEqual([1]);
    expect(Array.from(r.y[0])).toEqual([4, 5, 7]);
  });
  it("needs nothing for an equal figure and a whole react for any other change", () => {
    const drawn = { data: [trace([1, 2, 3])], layout: layout() };
    expect(redrawFor(drawn, { data: [trace([1, 2, 3])], layout: layout() }).kind).toBe("none");
    expect(redrawFor(null, drawn).kind).toBe("react");
    const ranged = layout();
    ranged.yaxis.range = [-20, 90];
    expect(redrawFor(drawn, { data: [trace([1, 2, 4])], layout: ranged }).kind).toBe("react"); // the axis moved
    expect(redrawFor(drawn, { data: [trace([1, 2, 4], "red")], layout: layout() }).kind).toBe("react"); // a style
    expect(redrawFor(drawn, { data: [trace([1, 2, 3]), trace([1, 2, 3])], layout: layout() }).kind).toBe("react"); // a trace more
    const moved = trace([1, 2, 3]);
    moved.x = new Float64Array([0, 0.5, 1.5]);
    expect(redrawFor(drawn, { data: [moved], layout: layout() }).kind).toBe("react"); // x is not restyled
  });
});

describe("snapshot", () => {
  it("is not changed by later edits of the original, and shares its typed arrays", () => {
    const l = layout();
    const t = trace([1, 2, 3]);
    const s = snapshot({ data: [t], layout: l });
    l.yaxis.range[0] = -99; // as plotly writes a zoom or an autorange back
    t.line.color = "red";
    expect(s.layout.yaxis.range).toEqual([-10, 90]);
    expect((s.data[0] as { line: { color: string } }).line.color).toBe("#1f77b4");
    expect((s.data[0] as { y: Float32Array }).y).toBe(t.y);
    expect(redrawFor(s, { data: [trace([1, 2, 3])], layout: layout() }).kind).toBe("none");
  });
});

describe("onFixedAxes", () => {
  const fig = (yaxis2: object) => ({
    data: [{ type: "scatter", y: [1] }, { type: "scatter", y: [2], yaxis: "y2" }, { type: "bar", y: [3] }],
    layout: { xaxis: { range: [0, 10] }, yaxis: { range: [-5, 5] }, yaxis2: yaxis2 },
  });
  it("is true only when every y axis of the traces has a range of its own", () => {
    expect(onFixedAxes(fig({ range: [0, 1] }), [0, 1])).toBe(true);
    expect(onFixedAxes(fig({}), [0, 1])).toBe(false); // y2 autoranged: new values may move it
    expect(onFixedAxes(fig({ range: [0, 1], autorange: true }), [1])).toBe(false);
    expect(onFixedAxes(fig({}), [0])).toBe(true); // trace 0 is not on y2
    expect(onFixedAxes(fig({ range: [0, 1] }), [2])).toBe(false); // a bar chart: redrawn, not moved
    expect(onFixedAxes({ data: [{ y: [1] }], layout: { yaxis: { range: [0, 1] } } }, [0])).toBe(true); // x: from x alone
    expect(onFixedAxes(fig({ range: [0, 1] }), [5])).toBe(false); // no such trace
  });
});
