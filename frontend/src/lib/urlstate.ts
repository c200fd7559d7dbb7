// The dashboard's view in the address: `#/session/ID?recording=R&dof=D&g.madgwick.beta=0.071`, so a
// reload or a shared link opens the same recording and DoF at the same gains (only the gains that differ
// from the session's run are written).

export type GainValues = Record<string, Record<string, number>>;

export interface ViewState {
  recording?: string;
  dof?: string;
  gains?: GainValues;
}

/** The view named by a location hash (`#/session/ID?…`); absent fields are undefined, and a gain that is not a
 * finite number is left out. */
export function readViewState(hash: string): ViewState {
  const q = hash.indexOf("?");
  if (q < 0) return {};
  const p = new URLSearchParams(hash.slice(q + 1));
  const gains: GainValues = {};
  for (const [key, value] of p) {
    const m = /^g\.([a-z][a-z0-9_]*)\.([A-Za-z_][A-Za-z0-9_]*)$/.exec(key);
    const v = Number(value);
    if (!m || value.trim() === "" || !Number.isFinite(v)) continue;
    (gains[m[1]] ??= {})[m[2]] = v;
  }
  return {
    recording: p.get("recording") ?? undefined, dof: p.get("dof") ?? undefined,
    gains: Object.keys(gains).length ? gains : undefined,
  };
}

/** The hash of a session's dashboard showing `view`. */
export function viewHash(sessionId: string, view: ViewState): string {
  const p = new URLSearchParams();
  if (view.recording) p.set("recording", view.recording);
  if (view.dof) p.set("dof", view.dof);
  for (const [f, values] of Object.entries(view.gains ?? {})) {
    for (const [g, v] of Object.entries(values)) if (Number.isFinite(v)) p.set(`g.${f}.${g}`, String(v));
  }
  const q = p.toString();
  return `#/session/${sessionId}${q ? "?" + q : ""}`;
}

/** The gains of `shown` that differ from `base` (the run's), per filter; undefined when none do. */
export function gainsDiff(shown: GainValues, base: GainValues): GainValues | undefined {
  const out: GainValues = {};
  for (const [f, values] of Object.entries(shown)) {
    for (const [g, v] of Object.entries(values)) {
      if (base[f]?.[g] !== v) (out[f] ??= {})[g] = v;
    }
  }
  return Object.keys(out).length ? out : undefined;
}
