import { describe, expect, it } from "vitest";
import { decodeArray, errorSeries, opticalNote, rows, timeAxis } from "./traces";

function encode(values: number[], shape: number[]) {
  const buf = new ArrayBuffer(4 * values.length);
  const v = new DataView(buf);
  values.forEach((x, i) => v.setFloat32(4 * i, x, true));
  let s = "";
  new Uint8Array(buf).forEach((b) => (s += String.fromCharCode(b)));
  return { dtype: "float32" as const, shape, data: btoa(s) };
}

describe("compact traces", () => {
  it("decodes little-endian float32 with NaN, DoF-major", () => {
    const e = encode([1.5, -2.25, NaN, 100, 0, 3.75], [2, 3]);
    const r = rows(e);
    expect(Array.from(r[0])).toEqual([1.5, -2.25, NaN]);
    expect(Array.from(r[1])).toEqual([100, 0, 3.75]);
  });
  it("decodes the bytes Python's numpy '<f4' writes", () => {
    // np.array([1.0, -0.5], '<f4').tobytes() == b'\x00\x00\x80?\x00\x00\x00\xbf'
    expect(Array.from(decodeArray({ dtype: "float32", shape: [2], data: "AACAPwAAAL8=" }))).toEqual([1, -0.5]);
  });
  it("rejects a payload of the wrong size", () => {
    expect(() => decodeArray({ dtype: "float32", shape: [3], data: "AACAPwAAAL8=" })).toThrow(/12 bytes/);
  });
  it("builds the time axis", () => {
    expect(Array.from(timeAxis(2, 20, 3))).toEqual([2, 2.05, 2.1]);
  });
  it("computes the error and its RMSE over finite samples", () => {
    const { err, rmse } = errorSeries([1, 2, 3, 4], [1, 0, NaN, 0]);
    expect(Array.from(err)).toEqual([0, 2, NaN, 4]);
    expect(rmse).toBeCloseTo(Math.sqrt((0 + 4 + 16) / 3), 12);
  });
});

describe("opticalNote", () => {
  const optical = ["I_MCP_flex", "I_MCP_abd", "I_PIP", "I_DIP"];
  it("says the thumb is not measured by the optical reference", () => {
    expect(opticalNote(["T_IP"], optical, [])).toMatch(/^this joint is not measured by the optical reference/);
    expect(opticalNote(["T_CMC_flex", "T_MCP", "T_IP"], optical, [])).toMatch(/^these joints are not measured/);
  });
  it("tells occlusion from a DoF the markers never give, and names a partly measured set's gaps", () => {
    expect(opticalNote(["I_PIP"], optical, [Number.NaN])).toBe("no VICON frames of this joint in this recording");
    expect(opticalNote(["I_PIP"], [], [])).toBe("this recording has no VICON");
    expect(opticalNote(["I_PIP"], optical, [2.5])).toBeNull();
    expect(opticalNote(["I_PIP", "T_IP"], optical, [2.5])).toBe("not measured by the optical reference: T_IP");
  });
});
