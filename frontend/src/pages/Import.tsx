import { useState } from "react";
import {
  api, errorText, saveText, uploadImport, type ImportColumn, type ImportMapping, type ImportProposal, type ImportResult,
} from "../api/client";
import { Progress } from "../components/Progress";
import { editColumn, mappingJson, missing, newColumn } from "../lib/importing";

/** Why a column's unit was taken from its values ('' when it was not). */
function guessedWhy(p: ImportProposal, column: string): string {
  return Object.entries(p.guessed ?? {}).find(([k]) => k.endsWith(`: ${column}`))?.[1] ?? "";
}

/** Bring your own glove: a folder of the glove's recordings → the server's proposed mapping,
 *  edited here → a stored session and `handbench check`'s report (docs/bring-your-own-glove.md). */
export function ImportPage() {
  const [folder, setFolder] = useState<{ file: File; path: string }[]>([]);
  const [saved, setSaved] = useState<File | null>(null);
  const [upload, setUpload] = useState<number | null>(null);
  const [busy, setBusy] = useState<string | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [prop, setProp] = useState<ImportProposal | null>(null);
  const [mapping, setMapping] = useState<ImportMapping | null>(null);
  const [kinds, setKinds] = useState<Record<string, string | null>>({});
  const [subject, setSubject] = useState("");
  const [handLength, setHandLength] = useState("");
  const [result, setResult] = useState<ImportResult | null>(null);
  const [writing, setWriting] = useState<{ step: string; progress: number } | null>(null);

  const learn = (p: ImportProposal) => {
    setProp(p);
    setMapping(p.mapping);
    setKinds(Object.fromEntries(p.recordings.map((r) => [r.id, r.kind ?? null])));
    setSubject((s) => s || p.folder);
  };

  const send = async () => {
    setError(null);
    setResult(null);
    if (!folder.length) return setError("choose the folder of recordings first");
    try {
      setUpload(0);
      learn(await uploadImport(folder, saved, setUpload));
    } catch (e) {
      setProp(null);
      setError(e instanceof Error ? e.message : String(e));
    } finally {
      setUpload(null);
    }
  };

  const repropose = async (m: ImportMapping) => {
    if (!prop) return;
    setError(null);
    setBusy("reading the files with the mapping…");
    const { data, error } = await api.POST("/api/imports/{import_id}/proposal", { params: { path: { import_id: prop.id } }, body: m });
    setBusy(null);
    if (error || !data) return setError(errorText(error));
    learn(data);
  };

  const loadMapping = async (f: File) => {
    try {
      await repropose(JSON.parse(await f.text()) as ImportMapping);
    } catch {
      setError(`${f.name} is not a JSON mapping`);
    }
  };

  const confirm = async () => {
    if (!prop || !mapping) return;
    setError(null);
    setBusy("writing the session and checking it…");
    const given = Object.fromEntries(Object.entries(kinds).filter((e): e is [string, string] => !!e[1]));
    // the service reports each step while it writes: read it until the answer comes
    let writingDone = false;
    setWriting({ step: "starting", progress: 0 });
    const follow = (async () => {
      while (!writingDone) {
        await new Promise((r) => setTimeout(r, 300));
        const { data: p } = await api.GET("/api/imports/{import_id}/progress", { params: { path: { import_id: prop.id } } });
        if (p && !writingDone) setWriting(p);
      }
    })();
    const { data, error } = await api.POST("/api/imports/{import_id}/session", {
      params: { path: { import_id: prop.id } },
      body: { mapping, subject: subject.trim(), hand_length_m: Number(handLength), kinds: given },
    });
    writingDone = true;
    await follow;
    setWriting(null);
    setBusy(null);
    if (error || !data) return setError(errorText(error));
    setResult(data);
    setProp(null);
  };

  const setColumn = (i: number, field: keyof ImportColumn, value: string) =>
    setMapping((m) => m && { ...m, columns: (m.columns ?? []).map((c, j) => (j === i ? editColumn(c, field, value, prop?.units ?? {}) : c)) });
  const todo = mapping ? missing(mapping, kinds, subject, handLength) : [];
  const allColumns = prop ? [...new Set(Object.values(prop.columns_by_file ?? {}).flat())] : [];
  const stems = prop ? [...new Set(Object.keys(prop.columns_by_file ?? {}).filter((f) => !f.toLowerCase().endsWith(".c3d"))
    .map((f) => f.split("/").pop()!.replace(/\.[^.]+$/, "")))] : [];

  return (
    <main>
      <h1>Import a glove's recordings</h1>
      <p className="muted">
        A folder with one sub-folder per recording (one file per sensor, or one wide file; CSV, TSV or C3D with IMU
        analog channels; an optional <code>events.csv</code>), or one wide file per recording.
        See <code>docs/bring-your-own-glove.md</code>.
      </p>
      <section className="bar">
        <label>Folder of recordings{" "}
          <input type="file" data-testid="import-folder" {...({ webkitdirectory: "", directory: "" } as Record<string, string>)}
            onChange={(e) => setFolder(Array.from(e.target.files ?? []).map((f) => ({ file: f, path: f.webkitRelativePath || f.name })))} />
        </label>
        <label>Saved mapping (optional){" "}
          <input type="file" accept=".json,application/json" data-testid="import-saved-mapping"
            onChange={(e) => setSaved(e.target.files?.[0] ?? null)} />
        </label>
        <button type="button" onClick={send} disabled={upload !== null} data-testid="import-upload">Read the files</button>
        {folder.length > 0 && <span className="muted">{folder.length} files</span>}
      </section>
      {upload !== null && <Progress label="upload" fraction={upload} testId="import-progress" />}
      {busy && <p className="muted" role="status" data-testid="import-busy">{busy}</p>}
      {writing && <Progress label={`importing: ${writing.step}`} fraction={writing.progress} testId="import-write-progress" />}
      {error && <p className="error" role="alert" data-testid="import-error">{error}</p>}

      {prop && mapping && (
        <>
          <h2>Recordings</h2>
          <table data-testid="import-recordings">
            <thead><tr><th>Recording</th><th>Files</th><th>C3D</th><th>Events</th><th>Kind</th></tr></thead>
            <tbody>
              {prop.recordings.map((r) => (
                <tr key={r.id}>
                  <td>{r.id}</td>
                  <td className="num">{r.files.length}</td>
                  <td>{r.c3d ?? "-"}</td>
                  <td>{r.events ?? "-"}</td>
                  <td>
                    <select aria-label={`kind of ${r.id}`} value={kinds[r.id] ?? ""}
                      onChange={(e) => setKinds((k) => ({ ...k, [r.id]: e.target.value || null }))}>
                      <option value="">choose…</option>
                      {(prop.kinds ?? []).map((k) => <option key={k}>{k}</option>)}
                    </select>
                  </td>
                </tr>
              ))}
            </tbody>
          </table>

          <h2>Clock</h2>
          <p className="bar">
            <label>Time column{" "}
              <select aria-label="time column" value={mapping.time?.column ?? ""}
                onChange={(e) => setMapping({ ...mapping, time: { ...mapping.time, column: e.target.value || null } })}>
                <option value="">none: rows at a fixed rate</option>
                {allColumns.map((c) => <option key={c}>{c}</option>)}
              </select>
            </label>
            <label>in{" "}
              <select aria-label="time unit" value={mapping.time?.unit ?? "s"}
                onChange={(e) => setMapping({ ...mapping, time: { ...mapping.time, unit: e.target.value as "s" } })}>
                {["s", "ms", "us", "ns"].map((u) => <option key={u}>{u}</option>)}
              </select>
            </label>
            <label>rows' rate (Hz, without a time column){" "}
              <input type="number" aria-label="rows' rate" value={mapping.time?.rate_hz ?? ""} min={1} max={10000}
                onChange={(e) => setMapping({ ...mapping, time: { ...mapping.time, rate_hz: e.target.value ? Number(e.target.value) : null } })} />
            </label>
          </p>

          {stems.length > 0 && (
            <>
              <h2>Files of one sensor</h2>
              <table data-testid="import-sensor-files">
                <thead><tr><th>File</th><th>Sensor</th></tr></thead>
                <tbody>
                  {stems.map((s) => (
                    <tr key={s}>
                      <td>{s}</td>
                      <td>
                        <select aria-label={`sensor of file ${s}`} value={mapping.sensor_files?.[s] ?? ""}
                          onChange={(e) => {
                            const sf = { ...(mapping.sensor_files ?? {}) };
                            if (e.target.value) sf[s] = e.target.value;
                            else delete sf[s];
                            setMapping({ ...mapping, sensor_files: sf });
                          }}>
                          <option value="">not one sensor's file</option>
                          {(prop.sensors ?? []).map((x) => <option key={x}>{x}</option>)}
                        </select>
                      </td>
                    </tr>
                  ))}
                </tbody>
              </table>
            </>
          )}

          <h2>Columns</h2>
          <table data-testid="import-columns">
            <thead><tr><th>Column</th><th>Sensor</th><th>Quantity</th><th>Axis</th><th>Unit</th><th>Scale (per count)</th><th>Offset</th><th /></tr></thead>
            <tbody>
              {(mapping.columns ?? []).map((c, i) => (
                <tr key={`${c.column}|${c.sensor ?? ""}|${i}`} data-testid={`column-${c.column}`}>
                  <td>{c.column}{guessedWhy(prop, c.column) && <small className="muted" title={guessedWhy(prop, c.column)}> (unit from the values)</small>}</td>
                  <td>
                    <select aria-label={`sensor of ${c.column}`} value={c.sensor ?? ""} onChange={(e) => setColumn(i, "sensor", e.target.value)}>
                      <option value="">the file's sensor</option>
                      {(prop.sensors ?? []).map((s) => <option key={s}>{s}</option>)}
                    </select>
                  </td>
                  <td>
                    <select aria-label={`quantity of ${c.column}`} value={c.quantity} onChange={(e) => setColumn(i, "quantity", e.target.value)}>
                      <option value="gyr">gyroscope</option><option value="acc">accelerometer</option><option value="mag">magnetometer</option>
                    </select>
                  </td>
                  <td>
                    <select aria-label={`axis of ${c.column}`} value={c.axis} onChange={(e) => setColumn(i, "axis", e.target.value)}>
                      {["x", "y", "z"].map((a) => <option key={a}>{a}</option>)}
                    </select>
                  </td>
                  <td>
                    <select aria-label={`unit of ${c.column}`} value={c.unit} onChange={(e) => setColumn(i, "unit", e.target.value)}>
                      <option value="">choose…</option>
                      {[...(prop.units?.[c.quantity] ?? []), "counts"].map((u) => <option key={u}>{u}</option>)}
                    </select>
                  </td>
                  <td>
                    {c.unit === "counts" && (
                      <>
                        <input type="text" size={10} aria-label={`scale of ${c.column}`} defaultValue={c.scale ?? ""}
                          onChange={(e) => setColumn(i, "scale", e.target.value)} />{" "}
                        <select aria-label={`scale unit of ${c.column}`} value={c.scale_unit ?? ""} onChange={(e) => setColumn(i, "scale_unit", e.target.value)}>
                          <option value="">unit…</option>
                          {(prop.units?.[c.quantity] ?? []).map((u) => <option key={u}>{u}</option>)}
                        </select>
                      </>
                    )}
                  </td>
                  <td>{c.unit === "counts" && <input type="text" size={6} aria-label={`offset of ${c.column}`} defaultValue={c.offset ?? ""}
                    onChange={(e) => setColumn(i, "offset", e.target.value)} />}</td>
                  <td><button type="button" aria-label={`drop ${c.column}`}
                    onClick={() => setMapping({ ...mapping, columns: (mapping.columns ?? []).filter((_, j) => j !== i) })}>Drop</button></td>
                </tr>
              ))}
            </tbody>
          </table>
          {(prop.ignored ?? []).length > 0 && (
            <p className="muted" data-testid="import-ignored">Not mapped:{" "}
              {[...new Set((prop.ignored ?? []).map((x) => x.split(": ").slice(1).join(": ")))].map((c) => (
                <button key={c} type="button" className="link" style={{ marginRight: "0.75rem" }}
                  onClick={() => setMapping({ ...mapping, columns: [...(mapping.columns ?? []), newColumn(c)] })}>+ {c}</button>))}
            </p>
          )}
          {(prop.open ?? []).length > 0 && (
            <ul className="error" data-testid="import-open">{(prop.open ?? []).map((o) => <li key={o}>{o}</li>)}</ul>
          )}

          <h2>Subject</h2>
          <p className="bar">
            <label>Id <input type="text" aria-label="subject id" value={subject} onChange={(e) => setSubject(e.target.value)} /></label>
            <label>Hand length (m, wrist crease to middle fingertip){" "}
              <input type="number" step="0.001" min={0.1} max={0.3} aria-label="hand length" value={handLength}
                onChange={(e) => setHandLength(e.target.value)} />
            </label>
          </p>
          <p className="bar">
            <button type="button" onClick={() => saveText(mappingJson({ ...mapping, kinds: Object.fromEntries(Object.entries(kinds).filter((e) => !!e[1])) as Record<string, string> }), `${prop.folder}-mapping.json`)}
              data-testid="import-download-mapping">Download the mapping (JSON)</button>
            <label className="button">Load a saved mapping…{" "}
              <input type="file" accept=".json,application/json" data-testid="import-load-mapping"
                onChange={(e) => e.target.files?.[0] && loadMapping(e.target.files[0])} />
            </label>
            <button type="button" onClick={() => repropose(mapping)} disabled={!!busy}>Read again with these columns</button>
            <button type="button" onClick={confirm} disabled={!!busy || todo.length > 0} data-testid="import-confirm">Import</button>
          </p>
          {todo.length > 0 && <ul className="muted" data-testid="import-todo">{todo.map((t) => <li key={t}>{t}</li>)}</ul>}
        </>
      )}

      {result && (
        <section data-testid="import-result">
          <h2 className={result.valid ? "ok" : "error"}>{result.valid ? "Imported: handbench check says valid" : "Imported, but check found problems"}</h2>
          <pre data-testid="check-result">{result.check_text.join("\n")}</pre>
          <p className="bar">
            <a href={`#/session/${result.session.id}`}>Open session {result.session.subject}'s dashboard</a>
            <button type="button" data-testid="import-save-mapping"
              onClick={() => saveText(mappingJson(result.mapping), `${result.session.subject}-mapping.json`)}>
              Save the mapping for the next recording (JSON)</button>
          </p>
        </section>
      )}
    </main>
  );
}
