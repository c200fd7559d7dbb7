// The dashboard's view in the address: `#/session/ID?recording=R&dof=D`, so a reload or a shared
// link opens the same recording and DoF.

export interface ViewState {
  recording?: string;
  dof?: string;
}

/** The view named by a location hash (`#/session/ID?…`); absent fields are undefined. */
export function readViewState(hash: string): ViewState {
  const q = hash.indexOf("?");
  if (q < 0) return {};
  const p = new URLSearchParams(hash.slice(q + 1));
  return { recording: p.get("recording") ?? undefined, dof: p.get("dof") ?? undefined };
}

/** The hash of a session's dashboard showing `view`. */
export function viewHash(sessionId: string, view: ViewState): string {
  const p = new URLSearchParams();
  if (view.recording) p.set("recording", view.recording);
  if (view.dof) p.set("dof", view.dof);
  const q = p.toString();
  return `#/session/${sessionId}${q ? "?" + q : ""}`;
}
