import { useCallback, useEffect, useState } from "react";
import { api, download, downloadStudyExport, errorText, type Schemas, type SessionInfo, type StudyInfo } from "../api/client";
import { EXPORT_FORMATS, exportFileName, type ExportFormat } from "../lib/exports";
import { Plot } from "../components/Plot";
import { Progress } from "../components/Progress";
import { ALGORITHMS, BEYOND_PAPER, LABELS, type Algorithm } from "../lib/algorithms";
import { settle } from "../lib/poll";
import { duplicateSubjects } from "../lib/subjects";
import { Optimise } from "./Optimise";

type Stats = Schemas["StudyStatistics"];

export function StudyPage() {
  const [sessions, setSessions] = useState<SessionInfo[]>([]);
  const [studies, setStudies] = useState<StudyInfo[]>([]);
  const [chosen, setChosen] = useState<Set<string>>(new Set());
  const [name, setName] = useState("my study");
  const [error, setError] = useState<string | null>(null);
  const [open, setOpen] = useState<StudyInfo | null>(null);
  const [stats, setStats] = useState<Stats | null>(null);
  const [extra, setExtra] = useState<Set<string>>(new Set()); // comparators beyond the paper to include
  const [exportFormat, setExportFormat] = useState<ExportFormat>("csv");
  const [exporting, setExporting] = useState<string | null>(null); // the study whose angles are being exported

  const load = useCallback(async () => {
    const [s, st] = await Promise.all([api.GET("/api/sessions"), api.GET("/api/studies")]);
    if (s.data) setSessions(s.data);
    if (st.data) setStudies(st.data);
  }, []);
  useEffect(() => void load(), [load]);

  const show = useCallback(async (st: StudyInfo) => {
    setOpen(st);
    setStats(null);
    const cur = await settle(st, async () => (await api.GET("/api/studies/{study_id}",
      { params: { path: { study_id: st.id } } })).data, setOpen, 500);
    if (!cur) return;
    await load();
    if (cur.status !== "done") return setError(`study ${cur.name} ${cur.status}: ${cur.error ?? ""}`);
    const { data, error } = await api.GET("/api/studies/{study_id}/statistics", { params: { path: { study_id: st.id } } });
    if (error) return setError(errorText(error));
    setStats(data);
  }, [load]);

  const create = async () => {
    setError(null);
    const paper = ALGORITHMS.filter((a) => !BEYOND_PAPER.has(a));
    const filters = [...paper, ...ALGORITHMS.filter((a) => extra.has(a))];
    const { data, error } = await api.POST("/api/studies", { body: { name, session_ids: [...chosen], filters } });
    if (error) return setError(errorText(error));
    await load();
    await show(data);
  };

  const exportAngles = async (st: StudyInfo) => {
    if (exporting) return;
    setExporting(st.id);
    setError(null);
    try {
      await downloadStudyExport(st.id, { format: exportFormat }, (d) => exportFileName(d, st.name, exportFormat));
    } catch (e) {
      setError(e instanceof Error ? e.message : String(e));
    } finally {
      setExporting(null);
    }
  };

  const remove = async (st: StudyInfo) => {
    if (!window.confirm(`Delete study ${st.name} and its results (the sessions stay)?`)) return;
    const { error } = await api.DELETE("/api/studies/{study_id}", { params: { path: { study_id: st.id } } });
    if (error) setError(errorText(error));
    if (open?.id === st.id) {
      setOpen(null);
      setStats(null);
    }
    await load();
  };

  const dupes = duplicateSubjects(sessions, chosen);
  const toggle = (id: string) => setChosen((c) => {
    const n = new Set(c);
    if (n.has(id)) n.delete(id);
    else n.add(id);
    return n;
  });

  return (
    <main>
      <h1>Study</h1>
      <p>Choose at least three sessions of different subjects; the study evaluates each, then computes the
        statistics of Table II (RM-ANOVA with Greenhouse–Geisser, Friedman, Bonferroni, Bayes factors).</p>
      <fieldset>
        <legend>Sessions</legend>
        {sessions.map((s) => (
          <label key={s.id} className="check">
            <input type="checkbox" checked={chosen.has(s.id)} onChange={() => toggle(s.id)} /> {s.name ?? s.subject}{" "}
            <small className="muted">{s.subject} · {s.id}</small>
          </label>
        ))}
        <label>Name <input value={name} onChange={(e) => setName(e.target.value)} /></label>
        {ALGORITHMS.filter((a) => BEYOND_PAPER.has(a)).map((a) => (
          <label key={a} className="check" title="Compare it with the paper's three algorithms in the statistics too">
            <input type="checkbox" data-testid={`study-include-${a}`} checked={extra.has(a)}
              onChange={() => setExtra((x) => { const n = new Set(x); if (n.has(a)) n.delete(a); else n.add(a); return n; })} />{" "}
            include {LABELS[a]}
          </label>
        ))}
        {dupes.length > 0 && (
          <p className="warning" role="alert" data-testid="study-duplicates">
            {dupes.map((d) => `Subject ${d.subject} is chosen ${d.sessions.length} times (${d.sessions.join(", ")})`).join("; ")}:
            a study compares different subjects — keep one session of each.
          </p>
        )}
        <button type="button" onClick={create} disabled={chosen.size < 3 || dupes.length > 0}>Create study ({chosen.size} chosen)</button>
      </fieldset>
      {error && <p className="error" role="alert">{error}</p>}
      <h2>Studies</h2>
      <label>Angles exported as{" "}
        <select value={exportFormat} onChange={(e) => setExportFormat(e.target.value as ExportFormat)} data-testid="study-export-format">
          {(Object.keys(EXPORT_FORMATS) as ExportFormat[]).map((f) => <option key={f} value={f}>{EXPORT_FORMATS[f]}</option>)}
        </select>
      </label>
      {exporting && <progress data-testid="study-export-busy" aria-label="building the study's export" />}
      <table className="list">
        <thead><tr><th>Name</th><th>Status</th><th>Sessions</th><th>Algorithms</th><th /></tr></thead>
        <tbody>
          {studies.map((st) => (
            <tr key={st.id}>
              <td><button type="button" className="link" onClick={() => show(st)}>{st.name}</button></td>
              <td>{st.status}</td>
              <td>{st.params.session_ids.length}</td>
              <td>{(st.params.filters ?? []).map((a) => LABELS[a] ?? a).join(", ")}</td>
              <td>
                {st.status === "done" && (["html", "pdf", "csv"] as const).map((f) => (
                  <button key={f} type="button" onClick={() => download(`/api/studies/${st.id}/report?format=${f}`, `handbench-${st.name}.${f === "csv" ? "zip" : f}`).catch((e) => setError(String(e.message ?? e)))}>
                    {f.toUpperCase()}
                  </button>
                ))}
                {st.status === "done" && (
                  <button type="button" onClick={() => download(`/api/studies/${st.id}/report?format=html&replay=true`, `handbench-${st.name}-3d.html`).catch((e) => setError(String(e.message ?? e)))}>
                    HTML with 3D replay
                  </button>
                )}
                <button type="button" data-testid={`export-study-${st.id}`} disabled={!!exporting} aria-busy={exporting === st.id}
                  title="Every session's joint angles at the study's gains and method, one folder per subject (docs/formats.md)"
                  onClick={() => void exportAngles(st)}>{exporting === st.id ? "Exporting angles…" : "Export angles"}</button>
                <button type="button" data-testid={`delete-study-${st.id}`} disabled={st.status === "queued" || st.status === "running"}
                  onClick={() => void remove(st)} aria-label={`delete study ${st.name}`}>Delete</button>
              </td>
            </tr>
          ))}
        </tbody>
      </table>
      {open && open.status !== "done" && <Progress label={`study ${open.name}: ${open.status}`} fraction={open.progress} testId="study-progress" />}
      {stats && (
        <table className="table-ii" data-testid="study-table">
          <caption>Table II — {stats.subjects.length} subjects ({stats.subjects.join(", ")})</caption>
          <thead><tr><th>Characteristic</th>{stats.algorithms.map((a) => <th key={a}>{LABELS[a]}</th>)}<th>Test</th></tr></thead>
          <tbody>
            {stats.table_ii.map((r) => (
              <tr key={r.field}><td>{r.label}</td>{r.cells.map((c, i) => <td key={i} className="num">{c}</td>)}<td className="test">{r.test}<br /><small>{r.posthoc}</small></td></tr>
            ))}
          </tbody>
        </table>
      )}
      {stats && (stats.two_way_table ?? []).length > 0 && (
        <table className="table-ii" data-testid="study-two-way">
          <caption>Two-way repeated-measures ANOVAs (as the paper's Figs. 6–7)</caption>
          <thead><tr><th>Analysis</th><th>Effect</th><th>Test</th></tr></thead>
          <tbody>
            {(stats.two_way_table ?? []).map((r) => (
              <tr key={`${r.analysis}-${r.effect}`}><td>{r.title}</td><td>{r.effect}</td><td className="test">{r.text}</td></tr>
            ))}
          </tbody>
        </table>
      )}
      {stats && ((stats.icc_table ?? []).length > 0 || (stats.synergy_table ?? []).length > 0) && (
        <section className="beyond" data-testid="study-beyond">
          <h3>Beyond the paper</h3>
          {(stats.icc_table ?? []).length > 0 && (
            <table className="table-ii" data-testid="study-icc">
              <caption>Internal consistency: intraclass correlation per DoF, median [range] over the DoFs (every DoF with its
                95 % CI in the CSV export's icc.csv)</caption>
              <thead><tr><th>Analysis</th><th>Algorithm</th><th>DoFs</th><th>targets × raters</th><th>ICC(2,1)</th><th>ICC(3,1)</th></tr></thead>
              <tbody>
                {(stats.icc_table ?? []).map((r) => (
                  <tr key={`${r.analysis}-${r.algorithm}`}><td>{r.what}</td><td>{LABELS[r.algorithm] ?? r.algorithm}</td>
                    <td className="num">{r.dofs}</td><td className="num">{r.n} × {r.k}</td>
                    <td className="num">{r.icc2}</td><td className="num">{r.icc3}</td></tr>
                ))}
              </tbody>
            </table>
          )}
          {(stats.synergy_table ?? []).length > 0 && (
            <table className="table-ii" data-testid="study-synergies">
              <caption>Kinematic synergies of the fingers' flexion over the static grasps: variance the first k components
                explain, and the largest principal angle to the optical reference's (means over subjects)</caption>
              <thead><tr><th>Algorithm</th>{(stats.synergy_ks ?? []).map((k) => <th key={k}>k = {k}</th>)}</tr></thead>
              <tbody>
                {(stats.synergy_table ?? []).map((r) => (
                  <tr key={r.algorithm}><td>{r.algorithm === "optical" ? "optical reference" : LABELS[r.algorithm as Algorithm] ?? r.algorithm}</td>
                    {r.cells.map((c, i) => <td key={i} className="num">{c}</td>)}</tr>
                ))}
              </tbody>
            </table>
          )}
        </section>
      )}
      {stats && (stats.excluded ?? []).length > 0 && (
        <div className="excluded" data-testid="study-excluded">
          <h3>Excluded ({(stats.excluded ?? []).length})</h3>
          <p>These sessions could not be evaluated; Table II and its statistics are without them.</p>
          <ul>{(stats.excluded ?? []).map((e) => <li key={e.session}><code>{e.session}</code>: {e.reason}</li>)}</ul>
        </div>
      )}
      {stats && Object.keys(stats.figures ?? {}).length > 0 && (
        <section className="figs" data-testid="study-figures">
          {Object.entries(stats.figures ?? {}).map(([k, f]) => <Plot key={k} fig={f as never} testId={`study-fig-${k}`} height={340} />)}
        </section>
      )}
      {stats && open?.status === "done" && <Optimise study={open} />}
    </main>
  );
}
