import { describe, expect, it } from "vitest";
import { fromSlider, gainsSummary, overrides, parseGain, sameGains, STEPS, toSlider, type GainSpec } from "./gains";

const beta: GainSpec = {
  name: "beta", label: "β", unit: "rad/s", default: 0.041, min: 0, max: 0.5, scale: "linear",
  accepts_min: 0, accepts_min_open: false, accepts_max: 100,
};
const noise: GainSpec = {
  name: "gyr_noise", label: "gyro noise", unit: "rad/s/√Hz", default: 8.73e-5, min: 1e-6, max: 1e-2, scale: "log",
  accepts_min: 0, accepts_min_open: true, accepts_max: null,
};

describe("gain sliders", () => {
  it("maps linear gains both ways", () => {
    expect(toSlider(beta, 0.25)).toBe(STEPS / 2);
    expect(fromSlider(beta, STEPS / 2)).toBe(0.25);
    expect(fromSlider(beta, toSlider(beta, 0.041))).toBe(0.041);
  });
  it("maps log gains by decades", () => {
    expect(toSlider(noise, 1e-4)).toBe(STEPS / 2); // 1e-6 … 1e-2: 1e-4 is half way
    expect(fromSlider(noise, STEPS / 4)).toBeCloseTo(1e-5, 12);
  });
  it("checks typed values", () => {
    expect(parseGain(beta, "0.1")).toBe(0.1);
    expect(parseGain(beta, "abc")).toMatch(/not a number/);
    expect(parseGain(beta, "0.7")).toBe(0.7); // beyond the slider, but the filter accepts it
    expect(parseGain(beta, "101")).toMatch(/at least 0 and at most 100 rad\/s/);
    expect(parseGain(beta, "-0.1")).toMatch(/at least 0/);
    expect(parseGain(noise, "0")).toMatch(/greater than 0/);
    expect(parseGain(noise, "5")).toBe(5); // no upper bound
  });
  it("pins the slider at its ends for values beyond its range", () => {
    expect(toSlider(beta, 0.7)).toBe(STEPS);
    expect(toSlider(noise, 1e-9)).toBe(0);
  });
  it("sends only changed gains", () => {
    expect(overrides([beta, noise], { beta: 0.041, gyr_noise: 2e-5 })).toEqual({ gyr_noise: 2e-5 });
  });
});

describe("the gains on screen against a run's", () => {
  const zeta: GainSpec = { ...beta, name: "zeta", label: "ζ", default: 0.02 };
  const alpha: GainSpec = { ...beta, name: "alpha", label: "α (weight of the gyro prediction)", unit: "", default: 0.85 };
  const filters = [{ name: "madgwick", label: "Madgwick", gains: [beta, zeta] }, { name: "gncf", label: "GN+CF", gains: [alpha] }];
  it("compares value by value, defaults filled in", () => {
    expect(sameGains(filters, { madgwick: { beta: 0.041, zeta: 0.02 } }, {})).toBe(true);
    expect(sameGains(filters, { madgwick: { beta: 0.05 } }, { madgwick: { beta: 0.05 } })).toBe(true);
    expect(sameGains(filters, { madgwick: { beta: 0.05 } }, {})).toBe(false);
    expect(sameGains(filters, {}, { gncf: { alpha: 0.9 } })).toBe(false);
  });
  it("says which gains differ from the paper's", () => {
    expect(gainsSummary(filters, { madgwick: { beta: 0.041, zeta: 0.02 }, gncf: { alpha: 0.85 } })).toBe("the paper's gains");
    expect(gainsSummary(filters, { madgwick: { beta: 0.05, zeta: 0.02 }, gncf: { alpha: 0.9 } }))
      .toBe("Madgwick: β 0.05 rad/s; GN+CF: α 0.9 (others at the paper's gains)");
  });
});
