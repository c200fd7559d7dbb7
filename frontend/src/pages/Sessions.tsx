import { useCallback, useEffect, useRef, useState } from "react";
import { api, DuplicateSession, errorText, followRun, uploadSession, type RunInfo, type SessionInfo } from "../api/client";
import { Progress } from "../components/Progress";

type Picked = { zip?: File; files?: { file: File; path: string }[] };

/** Files of a dropped folder, each with its path inside the folder (recursively). */
async function entryFiles(entry: FileSystemEntry, prefix = ""): Promise<{ file: File; path: string }[]> {
  if (entry.isFile) {
    const file = await new Promise<File>((res, rej) => (entry as FileSystemFileEntry).file(res, rej));
    return [{ file, path: prefix + entry.name }];
  }
  const reader = (entry as FileSystemDirectoryEntry).createReader();
  const all: FileSystemEntry[] = [];
  for (;;) {
    const batch = await new Promise<FileSystemEntry[]>((res, rej) => reader.readEntries(res, rej));
    if (!batch.length) break;
    all.push(...batch);
  }
  const nested = await Promise.all(all.map((e) => entryFiles(e, `${prefix}${entry.name}/`)));
  return nested.flat();
}

/** What the user chose, or why it cannot be a session. */
export function classify(files: { file: File; path: string }[]): Picked | string {
  if (files.length === 0) return "Nothing to upload.";
  if (files.length === 1 && !files[0].path.includes("/")) {
    return files[0].file.name.toLowerCase().endsWith(".zip")
      ? { zip: files[0].file }
      : `${files[0].file.name} is not a .zip file or a session folder.`;
  }
  if (!files.some((f) => f.path.split("/").pop() === "session.json"))
    return "The folder has no session.json: pick the session's own folder (see docs/session-format.md), or import a glove's own files.";
  return { files };
}

export function SessionsPage() {
  const [sessions, setSessions] = useState<SessionInfo[] | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [upload, setUpload] = useState<number | null>(null);
  const [run, setRun] = useState<RunInfo | null>(null);
  const [done, setDone] = useState<SessionInfo | null>(null);
  const [over, setOver] = useState(false);
  const [twin, setTwin] = useState<{ id: string; picked: Picked } | null>(null); // a duplicate upload, held
  const zipInput = useRef<HTMLInputElement>(null);
  const dirInput = useRef<HTMLInputElement>(null);

  const load = useCallback(async () => {
    const { data, error } = await api.GET("/api/sessions");
    if (error) setError(errorText(error));
    else setSessions(data);
  }, []);
  useEffect(() => void load(), [load]);

  const send = async (picked: Picked | string, allowDuplicate = false) => {
    setError(null);
    setDone(null);
    setRun(null);
    setTwin(null);
    if (typeof picked === "string") return setError(picked);
    try {
      setUpload(0);
      const s = await uploadSession(picked, setUpload, allowDuplicate);
      setUpload(1);
      const { data: r, error } = await api.POST("/api/sessions/{session_id}/runs", { params: { path: { session_id: s.id } }, body: {} });
      if (error || !r) throw new Error(errorText(error));
      setRun(r);
      const end = await followRun(r.id, setRun);
      if (end.status !== "done") throw new Error(`processing ${end.status}: ${end.error ?? ""}`);
      await load();  // the list has the new session when "processed" shows
      setDone(s);
    } catch (e) {
      setError(e instanceof Error ? e.message : String(e));
      if (e instanceof DuplicateSession) setTwin({ id: e.existingId, picked });
      await load();
    } finally {
      setUpload(null);
    }
  };

  const onDrop = async (e: React.DragEvent) => {
    e.preventDefault();
    setOver(false);
    const entries = Array.from(e.dataTransfer.items).map((i) => i.webkitGetAsEntry()).filter((x): x is FileSystemEntry => !!x);
    // folders come as entries; where the browser gives none, the dropped files themselves
    const files = entries.length
      ? (await Promise.all(entries.map((it) => entryFiles(it)))).flat()
      : Array.from(e.dataTransfer.files).map((f) => ({ file: f, path: f.name }));
    await send(classify(files));
  };

  const rename = async (s: SessionInfo, name: string) => {
    if (!name.trim() || name.trim() === (s.name ?? s.subject)) return;
    const { error } = await api.PATCH("/api/sessions/{session_id}", { params: { path: { session_id: s.id } }, body: { name: name.trim() } });
    if (error) setError(errorText(error));
    await load();
  };

  const sample = sessions?.find((s) => s.name === "sample session"); // handbench.api.app.SAMPLE_NAME

  const remove = async (s: SessionInfo) => {
    if (!window.confirm(`Delete session ${s.name ?? s.subject} (${s.id}) and its results?`)) return;
    const { error } = await api.DELETE("/api/sessions/{session_id}", { params: { path: { session_id: s.id } } });
    if (error) setError(errorText(error));
    await load();
  };

  return (
    <main>
      <section className="intro" data-testid="intro">
        <p>handbench measures how well an IMU sensing glove reconstructs the hand: it runs the sensor-fusion
          algorithms of Kieliba et al. (EKF, Gauss–Newton + complementary filter, Madgwick, and VQF beyond the paper)
          on your glove's recordings and compares their joint angles with optical motion capture (VICON).
          Tune each algorithm's gains live, read Table II of the paper for your data, and compare subjects in a study.</p>
        <p className="actions">
          {sample && <a className="button" href={`#/session/${sample.id}`} data-testid="open-sample">Open the sample session</a>}
          <a className="button" href="#/import" data-testid="open-import">Import your glove's data</a>
          <a className="button" href="#/study">Compare subjects in a study</a>
        </p>
      </section>
      <h1>Sessions</h1>
      <section
        className={`dropzone${over ? " over" : ""}`} data-testid="dropzone" tabIndex={0} role="button"
        aria-label="Upload a session: drop its folder or .zip here, or press Enter to choose a .zip"
        onDragOver={(e) => (e.preventDefault(), setOver(true))} onDragLeave={() => setOver(false)} onDrop={onDrop}
        onKeyDown={(e) => (e.key === "Enter" || e.key === " ") && zipInput.current?.click()}
      >
        <p>Drop a session folder (with <code>session.json</code>) or its <code>.zip</code> here.</p>
        <p>
          <button type="button" onClick={() => zipInput.current?.click()}>Choose a .zip…</button>{" "}
          <button type="button" onClick={() => dirInput.current?.click()}>Choose a folder…</button>
        </p>
        <input ref={zipInput} type="file" accept=".zip,application/zip" hidden data-testid="zip-input"
          onChange={(e) => e.target.files?.[0] && send(classify([{ file: e.target.files[0], path: e.target.files[0].name }]))} />
        <input ref={dirInput} type="file" hidden data-testid="dir-input"
          {...({ webkitdirectory: "", directory: "" } as Record<string, string>)}
          onChange={(e) => send(classify(Array.from(e.target.files ?? []).map((f) => ({ file: f, path: f.webkitRelativePath || f.name }))))} />
      </section>
      <p className="muted">
        A glove's own recordings (CSV/TSV as its logger writes them, or a C3D with IMU analog channels)?{" "}
        <a href="#/import" data-testid="import-link">Import them</a> into a session.
      </p>
      {upload !== null && <Progress label="upload" fraction={upload} testId="upload-progress" />}
      {run && run.status !== "done" && (
        <Progress label={`processing: ${run.step}`} fraction={run.progress} testId="run-progress" />
      )}
      {error && <p className="error" role="alert" data-testid="upload-error">{error}</p>}
      {twin && (
        <p data-testid="duplicate">
          <a href={`#/session/${twin.id}`}>Open the existing one</a>{" "}
          <button type="button" onClick={() => void send(twin.picked, true)}>Upload it again as a copy</button>
        </p>
      )}
      {done && (
        <p className="ok" data-testid="upload-done">
          Session {done.subject} processed. <a href={`#/session/${done.id}`}>Open its dashboard</a>
        </p>
      )}
      <table className="list" data-testid="sessions">
        <thead><tr><th>Name</th><th>Subject</th><th>Recordings</th><th>Hand length</th><th>Uploaded</th><th /></tr></thead>
        <tbody>
          {(sessions ?? []).map((s) => (
            <tr key={s.id}>
              <td><a href={`#/session/${s.id}`}>{s.name ?? s.subject}</a>{" "}
                <NameField session={s} onRename={(n) => void rename(s, n)} /></td>
              <td>{s.subject} <small className="muted">{s.id}</small></td>
              <td>{s.recordings.length}</td>
              <td className="num">{(s.hand_length_m * 100).toFixed(1)} cm</td>
              <td>{new Date(s.created * 1000).toLocaleString()}</td>
              <td><button type="button" onClick={() => remove(s)} aria-label={`delete ${s.subject}`}>Delete</button></td>
            </tr>
          ))}
        </tbody>
      </table>
      {sessions?.length === 0 && <p>No sessions yet: upload one above.</p>}
    </main>
  );
}

/** Rename a session in place: "Rename" opens a field; Enter or leaving it saves, Escape cancels. */
function NameField({ session, onRename }: { session: SessionInfo; onRename: (name: string) => void }) {
  const [text, setText] = useState<string | null>(null);
  if (text === null) {
    return <button type="button" className="link small" data-testid={`rename-${session.id}`}
                   onClick={() => setText(session.name ?? session.subject)}>Rename</button>;
  }
  const save = () => {
    onRename(text);
    setText(null);
  };
  return (
    <input autoFocus value={text} maxLength={200} aria-label={`name of session ${session.subject}`} data-testid={`name-${session.id}`}
      onChange={(e) => setText(e.target.value)} onBlur={save}
      onKeyDown={(e) => (e.key === "Enter" ? save() : e.key === "Escape" ? setText(null) : undefined)} />
  );
}
