import { describe, expect, it } from "vitest";
import { fromSlider, overrides, parseGain, STEPS, toSlider, type GainSpec } from "./gains";

const beta: GainSpec = { name: "beta", label: "β", unit: "rad/s", default: 0.041, min: 0, max: 0.5, scale: "linear" };
const noise: GainSpec = { name: "gyr_noise", label: "gyro noise", unit: "rad/s/√Hz", default: 8.73e-5, min: 1e-6, max: 1e-2, scale: "log" };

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
    expect(parseGain(beta, "0.7")).toMatch(/between 0 and 0.5 rad\/s/);
  });
  it("sends only changed gains", () => {
    expect(overrides([beta, noise], { beta: 0.041, gyr_noise: 2e-5 })).toEqual({ gyr_noise: 2e-5 });
  });
});
