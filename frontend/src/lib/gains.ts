// Slider positions ↔ gain values: linear, or logarithmic for gains spanning decades (EKF noise).
import type { Schemas } from "../api/client";

/** One tunable gain as /api/filters reports it (the filter registry's field metadata). */
export type GainSpec = Schemas["GainInfo"];

export const STEPS = 1000; // slider resolution

export function toSlider(g: GainSpec, value: number): number {
  const v = Math.min(g.max, Math.max(g.min, value));
  const f = g.scale === "log" ? Math.log(v / g.min) / Math.log(g.max / g.min) : (v - g.min) / (g.max - g.min);
  return Math.round(f * STEPS);
}

export function fromSlider(g: GainSpec, pos: number): number {
  const f = Math.min(STEPS, Math.max(0, pos)) / STEPS;
  const v = g.scale === "log" ? g.min * Math.pow(g.max / g.min, f) : g.min + f * (g.max - g.min);
  return Number(v.toPrecision(4));
}

/** A typed-in value: a finite number the filter accepts (its accepted range, which the backend
 * checks too; it may lie beyond the slider's), else an error message. */
export function parseGain(g: GainSpec, text: string): number | string {
  const v = Number(text.trim());
  if (text.trim() === "" || !Number.isFinite(v)) return `${g.label} is not a number.`;
  const unit = g.unit ? " " + g.unit : "";
  const low = g.accepts_min_open ? v <= g.accepts_min : v < g.accepts_min;
  const high = g.accepts_max !== null && v > g.accepts_max;
  if (low || high) {
    const from = `${g.accepts_min_open ? "greater than" : "at least"} ${g.accepts_min}`;
    return `${g.label} must be ${from}${g.accepts_max !== null ? ` and at most ${g.accepts_max}` : ""}${unit}.`;
  }
  return v;
}

/** Only the gains that differ from the paper's defaults (what a run or tune call sends). */
export function overrides(specs: GainSpec[], values: Record<string, number>): Record<string, number> {
  const out: Record<string, number> = {};
  for (const g of specs) if (values[g.name] !== undefined && values[g.name] !== g.default) out[g.name] = values[g.name];
  return out;
}

/** Every gain's value: the screen's, else the filter's default. */
function full(specs: GainSpec[], values: Record<string, number> | undefined): Record<string, number> {
  return Object.fromEntries(specs.map((g) => [g.name, values?.[g.name] ?? g.default]));
}

/** The gains on screen equal a run's (its overrides over the defaults), filter by filter. */
export function sameGains(filters: { name: string; gains: GainSpec[] }[], screen: Record<string, Record<string, number>>,
  runOverrides: Record<string, Record<string, unknown>> | undefined): boolean {
  return filters.every((f) => {
    const a = full(f.gains, screen[f.name]);
    const b = full(f.gains, runOverrides?.[f.name] as Record<string, number> | undefined);
    return f.gains.every((g) => a[g.name] === b[g.name]);
  });
}

/** The gains on screen in words: each filter's that differ from the paper's, else "the paper's gains". */
export function gainsSummary(filters: { name: string; label: string; gains: GainSpec[] }[],
  screen: Record<string, Record<string, number>>): string {
  const parts = filters.flatMap((f) => {
    const o = overrides(f.gains, screen[f.name] ?? {});
    const short = (label: string) => label.replace(/ \(.*\)$/, ""); // "β (gradient-descent gain)" → "β"
    const said = f.gains.filter((g) => g.name in o).map((g) => `${short(g.label)} ${o[g.name]}${g.unit ? " " + g.unit : ""}`);
    return said.length ? [`${f.label}: ${said.join(", ")}`] : [];
  });
  return parts.length ? parts.join("; ") + " (others at the paper's gains)" : "the paper's gains";
}
