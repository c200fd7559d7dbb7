// Which redraw a new figure needs.  A live tune changes a filter's angle and error series and
// nothing else: those `y` arrays alone are updated (components/Plot.tsx: on axes with ranges of
// their own a zero-length animation, which redraws those traces and not the layout — axes,
// annotations, legend — that did not change; else a restyle, which re-ranges autoranged axes).

function sameArray(a: ArrayLike<unknown>, b: ArrayLike<unknown>): boolean {
  if (a === b) return true;
  if (a.length !== b.length) return false;
  for (let i = 0; i < a.length; i++) if (a[i] !== b[i] && !(Number.isNaN(a[i]) && Number.isNaN(b[i]))) return false;
  return true;
}

function isArrayLike(v: unknown): v is ArrayLike<unknown> {
  return Array.isArray(v) || ArrayBuffer.isView(v);
}

/** Equal as figure values: arrays and typed arrays element by element (NaN equal to NaN), objects key by key. */
export function sameValue(a: unknown, b: unknown): boolean {
  if (a === b) return true;
  if (isArrayLike(a) && isArrayLike(b)) {
    if (Array.isArray(a) !== Array.isArray(b)) return false;
    if (!Array.isArray(a)) return sameArray(a, b);
    return a.length === b.length && a.every((v, i) => sameValue(v, (b as unknown[])[i]));
  }
  if (typeof a === "number" && typeof b === "number") return Number.isNaN(a) && Number.isNaN(b);
  if (!a || !b || typeof a !== "object" || typeof b !== "object") return false;
  const ka = Object.keys(a), kb = Object.keys(b);
  if (ka.length !== kb.length) return false;
  return ka.every((k) => sameValue((a as Record<string, unknown>)[k], (b as Record<string, unknown>)[k]));
}

export type Redraw =
  | { kind: "none" }
  | { kind: "restyle"; traces: number[]; y: ArrayLike<number>[] }
  | { kind: "react" };

/** How to go from the drawn figure to the new one: nothing, a restyle of some traces' `y` (when
 *  nothing else differs), or a whole `react`. */
export function redrawFor(drawn: { data: object[]; layout: object } | null, next: { data: object[]; layout: object }): Redraw {
  if (!drawn || drawn.data.length !== next.data.length || !sameValue(drawn.layout, next.layout)) return { kind: "react" };
  const traces: number[] = [];
  const y: ArrayLike<number>[] = [];
  for (let i = 0; i < next.data.length; i++) {
    const a = drawn.data[i] as Record<string, unknown>, b = next.data[i] as Record<string, unknown>;
    const keys = new Set([...Object.keys(a), ...Object.keys(b)]);
    for (const k of keys) if (k !== "y" && !sameValue(a[k], b[k])) return { kind: "react" };
    if (!sameValue(a.y, b.y)) {
      if (!isArrayLike(b.y)) return { kind: "react" };
      traces.push(i);
      y.push(b.y as ArrayLike<number>);
    }
  }
  return traces.length ? { kind: "restyle", traces, y } : { kind: "none" };
}

/** Whether every y axis the given (scatter) traces are drawn on has a range of its own (not
 *  autoranged): then new `y` values of theirs change no axis — an x axis' autorange depends on the
 *  x values, which a y-only update keeps — and moving those traces alone is a whole redraw's
 *  result.  A trace's y axis is its `yaxis` ("y", "y2", …: layout keys "yaxis", "yaxis2"). */
export function onFixedAxes(fig: { data: object[]; layout: object }, traces: number[]): boolean {
  const layout = fig.layout as Record<string, { range?: unknown; autorange?: unknown } | undefined>;
  const fixed = (ref: unknown) => {
    const id = typeof ref === "string" && ref.startsWith("y") ? ref.slice(1) : "";
    const ax = layout[`yaxis${id === "1" ? "" : id}`];
    return !!ax && Array.isArray(ax.range) && ax.range.length === 2 && ax.autorange !== true;
  };
  return traces.every((i) => {
    const t = fig.data[i] as Record<string, unknown> | undefined;
    return !!t && (t.type === undefined || t.type === "scatter") && fixed(t.yaxis);
  });
}

/** A copy of a figure part that plotly's later edits of the objects it was given (autorange written
 *  back into the layout, a zoom) do not reach: objects and lists copied, typed arrays (never
 *  edited in place) shared. */
export function snapshot<T>(v: T): T {
  if (ArrayBuffer.isView(v) || v === null || typeof v !== "object") return v;
  if (Array.isArray(v)) return v.map(snapshot) as T;
  const out: Record<string, unknown> = {};
  for (const [k, x] of Object.entries(v)) out[k] = snapshot(x);
  return out as T;
}
