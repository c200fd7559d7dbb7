import { describe, expect, it } from "vitest";
import { syncText } from "./sync";

describe("syncText", () => {
  it("says a high confidence plainly, with no hint", () => {
    const s = syncText({ offset_s: 1.2345, drift: 2.2e-5, correlation: 0.81, sharpness: 2.4, confidence: "high", source: "estimated" });
    expect(s.text).toBe("VICON synchronisation: high confidence (correlation 0.81, peak 2.40× the next lag; offset 1.234 s, drift 22.0 ppm)");
    expect(s.hint).toBeNull();
  });
  it("gives a plain-words hint when the confidence is medium or low", () => {
    const m = syncText({ offset_s: 0.5, drift: 0, correlation: 0.39, sharpness: 1.2, confidence: "medium", source: "estimated" });
    expect(m.text).toContain("medium confidence (correlation 0.39");
    expect(m.hint).toMatch(/^The clocks match, but not sharply/);
    const l = syncText({ offset_s: 0.5, drift: 0, correlation: 0.1, sharpness: 1.0, confidence: "low", source: "estimated", note: "short" });
    expect(l.hint).toMatch(/could not be matched with confidence.*\(short\)$/);
  });
  it("names a clock given in the manifest", () => {
    expect(syncText({ offset_s: 0, drift: 0, confidence: "given", source: "manifest" }).text)
      .toBe("VICON clock given in the session (offset 0.000 s, drift 0.0 ppm)");
  });
});
