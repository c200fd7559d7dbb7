import { describe, expect, it } from "vitest";
import { gainsDiff, readViewState, viewHash } from "./urlstate";

describe("the view in the address", () => {
  it("round-trips recording and DoF, escaped", () => {
    const h = viewHash("a1b2", { recording: "static grasps&1", dof: "finger:I" });
    expect(h).toBe("#/session/a1b2?recording=static+grasps%261&dof=finger%3AI");
    expect(readViewState(h)).toEqual({ recording: "static grasps&1", dof: "finger:I", gains: undefined });
  });
  it("reads nothing from a bare session hash", () => {
    expect(readViewState("#/session/a1b2")).toEqual({});
    expect(readViewState("#/session/a1b2?dof=I_PIP")).toEqual({ recording: undefined, dof: "I_PIP", gains: undefined });
    expect(viewHash("a1b2", {})).toBe("#/session/a1b2");
  });
  it("round-trips the gains that differ from the run's, and drops what is no number", () => {
    const run = { madgwick: { beta: 0.041, zeta: 0.02 }, gncf: { alpha: 0.85 } };
    const shown = { madgwick: { beta: 0.071, zeta: 0.02 }, gncf: { alpha: 0.85 } };
    const diff = gainsDiff(shown, run);
    expect(diff).toEqual({ madgwick: { beta: 0.071 } });
    expect(gainsDiff(run, run)).toBeUndefined();
    const h = viewHash("a1b2", { recording: "r", gains: diff });
    expect(h).toBe("#/session/a1b2?recording=r&g.madgwick.beta=0.071");
    expect(readViewState(h).gains).toEqual({ madgwick: { beta: 0.071 } });
    expect(readViewState("#/session/x?g.madgwick.beta=abc&g.ekf.acc_noise=&g.Bad-name.x=1&g.vqf.tau_acc=1e400").gains)
      .toBeUndefined();
  });
});
