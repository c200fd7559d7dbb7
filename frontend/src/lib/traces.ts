// Decoding the service's compact traces: each array is base64 of little-endian float32 bytes,
// DoF-major ([dofs, samples]); sample i lies at t0_s + i / rate_hz (see handbench.api.encoding).

export interface EncodedArray {
  dtype: "float32";
  shape: number[];
  data: string;
}

/** The float32 values of an encoded array (a copy, aligned). */
export function decodeArray(e: EncodedArray): Float32Array {
  if (e.dtype !== "float32") throw new Error(`unsupported dtype ${e.dtype}`);
  const bin = atob(e.data);
  const n = e.shape.reduce((a, b) => a * b, 1);
  if (bin.length !== 4 * n) throw new Error(`expected ${4 * n} bytes for shape [${e.shape}], got ${bin.length}`);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  const view = new DataView(bytes.buffer);
  const out = new Float32Array(n);
  for (let i = 0; i < n; i++) out[i] = view.getFloat32(4 * i, true); // little-endian on every host
  return out;
}

/** One row per DoF of a [dofs, samples] array. */
export function rows(e: EncodedArray): Float32Array[] {
  const flat = decodeArray(e);
  const [nd, ns] = e.shape;
  return Array.from({ length: nd }, (_, d) => flat.subarray(d * ns, (d + 1) * ns));
}

/** The glove-time axis of a trace. */
export function timeAxis(t0: number, rateHz: number, n: number): Float64Array {
  const t = new Float64Array(n);
  for (let i = 0; i < n; i++) t[i] = t0 + i / rateHz;
  return t;
}

/** Per-sample error a − b and its RMSE over samples where both are finite (NaN if none). */
export function errorSeries(a: ArrayLike<number>, b: ArrayLike<number>): { err: Float64Array; rmse: number } {
  const n = Math.min(a.length, b.length);
  const err = new Float64Array(n);
  let s = 0;
  let k = 0;
  for (let i = 0; i < n; i++) {
    const d = a[i] - b[i];
    err[i] = d;
    if (Number.isFinite(d)) {
      s += d * d;
      k++;
    }
  }
  return { err, rmse: k ? Math.sqrt(s / k) : NaN };
}

/** What the optical reference says about the DoFs on a plot: nothing where its marker set gives none of
 * them (the thumb: handbench's VICON marker model has no thumb angles), or no frames here (occluded). */
export function opticalNote(dofs: readonly string[], opticalDofs: readonly string[], rmse: readonly number[]): string | null {
  if (!opticalDofs.length) return "this recording has no VICON";
  const measured = dofs.filter((d) => opticalDofs.includes(d));
  if (!measured.length) {
    return `${dofs.length > 1 ? "these joints are" : "this joint is"} not measured by the optical reference `
      + "(its marker model gives the fingers' MCP, PIP and DIP angles, none of the thumb's)";
  }
  if (!rmse.some(Number.isFinite)) return "no VICON frames of this joint in this recording";
  if (measured.length < dofs.length) {
    return `not measured by the optical reference: ${dofs.filter((d) => !opticalDofs.includes(d)).join(", ")}`;
  }
  return null;
}
