// The typed API client: paths and types generated from shared/openapi.json (npm run gen), the
// request code from openapi-fetch.  Uploads (which need progress) and server-sent events (which
// need the Authorization header) go through the small helpers below, typed with the same schema.
import createClient, { type Middleware } from "openapi-fetch";
import { errorText } from "../lib/messages";
import type { components, paths } from "./schema";

export { errorText };

export type Schemas = components["schemas"];
export type SessionInfo = Schemas["SessionInfo"];
export type RunInfo = Schemas["RunInfo"];
export type Traces = Schemas["Traces"];
export type TuneResult = Schemas["TuneResult"];
export type FilterInfo = Schemas["FilterInfo"];
export type StudyInfo = Schemas["StudyInfo"];
export type ApiErrorBody = Schemas["ErrorBody"];
export type ExportRequestBody = Schemas["ExportRequest"];
export type ImportProposal = Schemas["ImportProposal"];
export type ImportMapping = Schemas["ImportMapping"];
export type ImportColumn = Schemas["ImportColumn"];
export type ImportResult = Schemas["ImportResult"];

const TOKEN_KEY = "handbench-token";

/** The access token: from `?token=` once (then kept for the tab), else none. */
export function accessToken(): string | null {
  const fromUrl = new URLSearchParams(window.location.search).get("token");
  if (fromUrl) sessionStorage.setItem(TOKEN_KEY, fromUrl);
  return sessionStorage.getItem(TOKEN_KEY);
}

function authHeaders(): Record<string, string> {
  const t = accessToken();
  return t ? { Authorization: `Bearer ${t}` } : {};
}

const auth: Middleware = {
  onRequest({ request }) {
    for (const [k, v] of Object.entries(authHeaders())) request.headers.set(k, v);
    return request;
  },
};

export const api = createClient<paths>({ baseUrl: window.location.origin });
api.use(auth);

/** An upload refused because the same session is stored already (HTTP 409, code `duplicate`). */
export class DuplicateSession extends Error {
  constructor(message: string, readonly existingId: string) {
    super(message);
  }
}

/** Upload a session (one .zip as `file`, or a folder's files as `files`) with upload progress. */
export function uploadSession(
  parts: { zip?: File; files?: { file: File; path: string }[] },
  onProgress: (fraction: number) => void,
  allowDuplicate = false,
): Promise<SessionInfo> {
  const form = new FormData();
  if (parts.zip) form.append("file", parts.zip, parts.zip.name);
  for (const f of parts.files ?? []) form.append("files", f.file, f.path);
  return postForm<SessionInfo>(allowDuplicate ? "/api/sessions?allow_duplicate=true" : "/api/sessions", form, onProgress);
}

/** Upload a folder of a glove's recordings (and, optionally, a saved mapping) for import: the
 *  server answers with what it found and the mapping it proposes. */
export function uploadImport(files: { file: File; path: string }[], mapping: File | null,
  onProgress: (fraction: number) => void): Promise<ImportProposal> {
  const form = new FormData();
  for (const f of files) form.append("files", f.file, f.path);
  if (mapping) form.append("mapping", mapping, mapping.name);
  return postForm<ImportProposal>("/api/imports", form, onProgress);
}

/** POST a multipart form with upload progress; resolves with the 201's body, rejects with the
 *  service's message. */
function postForm<T>(url: string, form: FormData, onProgress: (fraction: number) => void): Promise<T> {
  return new Promise((resolve, reject) => {
    const xhr = new XMLHttpRequest();
    xhr.open("POST", url);
    for (const [k, v] of Object.entries(authHeaders())) xhr.setRequestHeader(k, v);
    xhr.upload.onprogress = (e) => e.lengthComputable && onProgress(e.loaded / e.total);
    xhr.onload = () => {
      let body: unknown = null;
      try {
        body = JSON.parse(xhr.responseText);
      } catch {
        /* not JSON */
      }
      const err = body as Schemas["DuplicateBody"] | ApiErrorBody | null;
      if (xhr.status === 201) resolve(body as T);
      else if (xhr.status === 409 && err?.code === "duplicate" && "session_id" in err) reject(new DuplicateSession(errorText(err), err.session_id));
      else reject(new Error(errorText(body, `upload failed (HTTP ${xhr.status})`)));
    };
    xhr.onerror = () => reject(new Error("upload failed: the service is not reachable"));
    xhr.send(form);
  });
}

/** Save text as a download (a mapping's JSON). */
export function saveText(text: string, filename: string, type = "application/json"): void {
  saveBlob(new Blob([text], { type }), filename);
}

/** Follow a run's server-sent progress events until it ends (fetch-based, so the token travels). */
export async function followRun(runId: string, onEvent: (run: RunInfo) => void, signal?: AbortSignal): Promise<RunInfo> {
  const res = await fetch(`/api/runs/${runId}/events`, { headers: authHeaders(), signal });
  if (!res.ok || !res.body) throw new Error(`progress stream failed (HTTP ${res.status})`);
  const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
  let buf = "";
  let last: RunInfo | null = null;
  for (;;) {
    const { value, done } = await reader.read();
    if (done) break;
    buf += value;
    let cut: number;
    while ((cut = buf.indexOf("\n\n")) >= 0) {
      const block = buf.slice(0, cut);
      buf = buf.slice(cut + 2);
      const data = block.split("\n").find((l) => l.startsWith("data:"));
      if (data) {
        last = JSON.parse(data.slice(5)) as RunInfo;
        onEvent(last);
      }
    }
  }
  if (!last) throw new Error("the progress stream ended without an event");
  return last;
}

/** Download an authenticated GET as a file, reporting the fraction received (when the size is known). */
export async function download(path: string, filename: string, onProgress?: (fraction: number) => void): Promise<void> {
  const res = await fetch(path, { headers: authHeaders() });
  if (!res.ok) {
    let body: unknown = null;
    try {
      body = await res.json();
    } catch {
      /* not JSON */
    }
    throw new Error(errorText(body, `export failed (HTTP ${res.status})`));
  }
  const total = Number(res.headers.get("content-length") ?? 0);
  if (!onProgress || !res.body || !(total > 0)) return saveBlob(await res.blob(), filename);
  const reader = res.body.getReader();
  const parts: Uint8Array[] = [];
  let got = 0;
  for (;;) {
    const { value, done } = await reader.read();
    if (done) break;
    parts.push(value);
    got += value.length;
    onProgress(Math.min(1, got / total));
  }
  saveBlob(new Blob(parts as BlobPart[], { type: res.headers.get("content-type") ?? "application/octet-stream" }), filename);
}

/** Build a stored session's export (a zip) through the typed client and save it; rejects with the
 *  service's message (404 / 409 / 422). */
export async function downloadExport(sessionId: string, body: ExportRequestBody,
  filename: (disposition: string | null) => string): Promise<void> {
  const { data, error, response } = await api.POST("/api/sessions/{session_id}/export", {
    params: { path: { session_id: sessionId } }, body, parseAs: "blob",
  });
  if (error || !data) throw new Error(errorText(error, `export failed (HTTP ${response.status})`));
  saveBlob(data as Blob, filename(response.headers.get("content-disposition")));
}

/** Build a study's export (every session, at the study's gains and method) and save it. */
export async function downloadStudyExport(studyId: string, body: Schemas["StudyExportRequest"],
  filename: (disposition: string | null) => string): Promise<void> {
  const { data, error, response } = await api.POST("/api/studies/{study_id}/export", {
    params: { path: { study_id: studyId } }, body, parseAs: "blob",
  });
  if (error || !data) throw new Error(errorText(error, `export failed (HTTP ${response.status})`));
  saveBlob(data as Blob, filename(response.headers.get("content-disposition")));
}

function saveBlob(blob: Blob, filename: string): void {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/** Where the 3D viewer is: its page and its websocket (path and key), as the service gives them. */
export interface ViewerAddress {
  url: string;
  socket: string;
}

/** The viewer page's address.  The dashboard frames it sandboxed — an opaque origin in a process
 * of its own, so viser's rendering never holds up this page's plots and sliders — and such a page
 * sends no cookie: its websocket carries the key the service gave (viser's `websocket` parameter);
 * the token (when the service has one) is passed for the page itself. */
export function viewerUrl(v: ViewerAddress): string {
  const t = accessToken();
  const q = new URLSearchParams({
    // viser at a fixed pixel ratio (≤ 1.5): its adaptive one re-sizes the canvas whenever the frame
    // rate dips (software WebGL while playing), each resize costing more than the frames it saves
    fixedDpr: String(Math.min(window.devicePixelRatio || 1, 1.5)),
    websocket: `${window.location.protocol === "https:" ? "wss" : "ws"}://${window.location.host}${v.socket}`,
  });
  if (t) q.set("token", t);
  return `${v.url}?${q.toString()}`;
}
