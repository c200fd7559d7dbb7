/** A recording's VICON synchronisation in words for the dashboard: how sure it is, on what evidence, and
 * — when it is not sure — what that means for the errors on screen and what to do. */
export interface SyncLike {
  offset_s: number;
  drift: number;
  correlation?: number | null;
  sharpness?: number | null;
  confidence?: "high" | "medium" | "low" | "given";
  source?: "estimated" | "manifest";
  note?: string;
}

export function syncText(s: SyncLike): { text: string; hint: string | null } {
  const clock = `offset ${s.offset_s.toFixed(3)} s, drift ${(s.drift * 1e6).toFixed(1)} ppm`;
  if (s.source === "manifest") return { text: `VICON clock given in the session (${clock})`, hint: null };
  const corr = s.correlation == null ? "" : `correlation ${s.correlation.toFixed(2)}`;
  const sharp = s.sharpness == null ? "" : `, peak ${s.sharpness.toFixed(2)}× the next lag`;
  const confidence = s.confidence ?? "high";
  const text = `VICON synchronisation: ${confidence} confidence (${corr}${sharp}; ${clock})`;
  if (confidence === "high") return { text, hint: null };
  const hint = (confidence === "low"
    ? "The glove and VICON clocks could not be matched with confidence: errors against VICON here may be a clock "
      + "offset rather than the filter's. "
    : "The clocks match, but not sharply: small timing errors may add to the errors against VICON. ")
    + "Movements with clear starts and stops in the recording help; a known offset can be given in session.json "
    + "(vicon_sync)." + (s.note ? ` (${s.note})` : "");
  return { text, hint };
}
