import { describe, expect, it } from "vitest";
import { readViewState, viewHash } from "./urlstate";

describe("the view in the address", () => {
  it("round-trips recording and DoF, escaped", () => {
    const h = viewHash("a1b2", { recording: "static grasps&1", dof: "finger:I" });
    expect(h).toBe("#/session/a1b2?recording=static+grasps%261&dof=finger%3AI");
    expect(readViewState(h)).toEqual({ recording: "static grasps&1", dof: "finger:I" });
  });
  it("reads nothing from a bare session hash", () => {
    expect(readViewState("#/session/a1b2")).toEqual({});
    expect(viewHash("a1b2", {})).toBe("#/session/a1b2");
  });
});
