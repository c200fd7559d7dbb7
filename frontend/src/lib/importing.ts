// The import page's edits of a mapping (docs/bring-your-own-glove.md): pure functions, tested in
// importing.test.ts.
import type { ImportColumn, ImportMapping } from "../api/client";

/** The mapping as a JSON file: without the nulls the service fills in, so that it reads like the
 *  documented format (and loads with `handbench import --mapping`). */
export function mappingJson(m: ImportMapping): string {
  const drop = (o: Record<string, unknown>) => Object.fromEntries(Object.entries(o).filter(([, v]) => v !== null && v !== undefined));
  const doc = {
    format: m.format ?? "handbench-import-mapping", version: m.version ?? 1,
    time: drop({ ...(m.time ?? {}) }), rates: drop({ ...(m.rates ?? {}) }),
    sensor_files: m.sensor_files ?? {},
    columns: (m.columns ?? []).map((c) => drop({ ...c, ...(c.unit === "counts" ? {} : { scale: null, scale_unit: null, offset: null }) })),
    kinds: m.kinds ?? {},
  };
  return JSON.stringify(doc, null, 1) + "\n";
}

/** One column's entry with a field changed; a quantity change keeps the unit only if the new
 *  quantity has it (else the unit is left to choose). */
export function editColumn(c: ImportColumn, field: keyof ImportColumn, value: string, units: Record<string, string[]>): ImportColumn {
  const next: ImportColumn = { ...c };
  if (field === "scale" || field === "offset") {
    const v = value.trim() === "" ? null : Number(value);
    next[field] = v !== null && Number.isFinite(v) ? v : null;
  } else if (field === "sensor") {
    next.sensor = value === "" ? null : value;
  } else if (field === "quantity") {
    next.quantity = value as ImportColumn["quantity"];
    if (c.unit !== "counts" && !(units[value] ?? []).includes(c.unit)) next.unit = "";
    if (c.unit === "counts" && c.scale_unit && !(units[value] ?? []).includes(c.scale_unit)) next.scale_unit = null;
  } else {
    (next as Record<string, unknown>)[field] = value;
  }
  return next;
}

/** A new entry for a column the proposal left out, guessed from the quantity words in its name. */
export function newColumn(column: string): ImportColumn {
  const low = column.toLowerCase();
  const quantity: ImportColumn["quantity"] = /mag|magn/.test(low) ? "mag" : /acc/.test(low) ? "acc" : "gyr";
  const axis = (/([xyz])\W*$/.exec(low)?.[1] ?? "x") as ImportColumn["axis"];
  return { column, sensor: null, quantity, axis, unit: "" };
}

/** What the page must have before it can import: each problem in words (empty: ready). */
export function missing(m: ImportMapping, kinds: Record<string, string | null | undefined>, subject: string, handLength: string): string[] {
  const out: string[] = [];
  for (const c of m.columns ?? []) {
    if (!c.unit) out.push(`${c.column}: choose a unit`);
    else if (c.unit === "counts" && (!c.scale || !c.scale_unit)) out.push(`${c.column}: counts need a scale and its unit`);
  }
  for (const [rid, kind] of Object.entries(kinds)) if (!kind) out.push(`${rid}: choose the kind of recording`);
  if (!m.time?.column && !m.time?.rate_hz) out.push("choose the time column, or give the rows' rate");
  if (!subject.trim()) out.push("give the subject's id");
  const hl = Number(handLength);
  if (!(hl >= 0.1 && hl <= 0.3)) out.push("give the hand length in metres (0.10–0.30)");
  return out;
}
