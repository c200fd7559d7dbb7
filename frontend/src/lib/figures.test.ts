import { describe, expect, it } from "vitest";
import { fmt, merged, poseErrors, pointingRmse, type Metrics } from "./figures";

const run: Metrics = {
  static_dof_error_deg: 3,
  pointing_rmse_deg: 5,
  pointing_rmse_per_trial_deg: [4, 6],
  static_per_grasp: [
    { label: "pen", trial: 1, pose_error_deg: 2, dof_error_deg: [] },
    { label: "pen", trial: 2, pose_error_deg: 4, dof_error_deg: [] },
    { label: "ball", trial: 1, pose_error_deg: null, dof_error_deg: [] },
  ],
};

describe("dashboard figures", () => {
  it("lays a tune call's metrics over the run's", () => {
    const m = merged(run, { pointing_rmse_deg: 2, pointing_rmse_per_trial_deg: [1, 3], static_dof_error_deg: null });
    expect(m.pointing_rmse_deg).toBe(2);
    expect(m.static_dof_error_deg).toBe(3); // not in the tuned recording: the run's value stays
  });
  it("averages a grasp's trials and keeps missing ones missing", () => {
    const f = poseErrors({ ekf: run } as never);
    const d = f.data[0] as { x: string[]; y: (number | null)[] };
    expect(d.x).toEqual(["ball", "pen"]);
    expect(d.y).toEqual([null, 3]);
  });
  it("labels pointing trials", () => {
    const d = pointingRmse({ madgwick: run } as never).data[0] as { x: string[]; name: string };
    expect(d.x).toEqual(["trial 1", "trial 2"]);
    expect(d.name).toBe("Madgwick");
  });
  it("formats values", () => {
    expect(fmt(1.23456)).toBe("1.23");
    expect(fmt(null)).toBe("–");
    expect(fmt(NaN, 3)).toBe("–");
  });
});
