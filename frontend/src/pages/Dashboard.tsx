import { memo, useCallback, useEffect, useMemo, useRef, useState } from "react";
import {
  api, download, downloadExport, errorText, followRun, viewerUrl, type ViewerAddress,
  type FilterInfo, type RunInfo, type Schemas, type SessionInfo, type Traces,
} from "../api/client";
import { GainPanel } from "../components/GainPanel";
import { Plot } from "../components/Plot";
import { Progress } from "../components/Progress";
import { Timeline } from "../components/Timeline";
import { ALGORITHMS, COLORS, LABELS, serviceFilters, type Algorithm } from "../lib/algorithms";
import {
  dofErrors, fmt, headlineMetric, merged, pointingRmse, poseErrors, repeatability, TABLE_II, type Figure, type Metrics,
} from "../lib/figures";
import { EXPORT_FORMATS, exportFileName, exportRequest, type ExportFormat } from "../lib/exports";
import { coalesce, type Coalesced } from "../lib/coalesce";
import { choiceLabel, chosenDofs, dofGroups } from "../lib/dofs";
import { gainsSummary, overrides, sameGains } from "../lib/gains";
import { extent, niceRange, traceFigure, type Segment, type Series } from "../lib/tracefig";
import { opticalNote, rows, timeAxis } from "../lib/traces";
import { syncText } from "../lib/sync";
import { gainsDiff, readViewState, viewHash } from "../lib/urlstate";

type RunResult = Schemas["RunResult"];
type JointMethod = Schemas["RunRequest"]["method"] & string;

/** The joint-angle methods (backend: handbench.kinematics.joints.METHODS), as the picker names them. */
const METHOD_LABELS: Record<JointMethod, string> = {
  anatomical: "anatomical: fingers' flexion from tilts (default)",
  relative: "relative rotation, filters' headings as they are",
  paper: "paper: roll differences (flexion only)",
  opensense: "OpenSense: OpenSim IMU placement + IK on the hand model (slow)",
};
type Gains = Record<Algorithm, Record<string, number>>;

type Decoded = Series;

function decode(tr: Traces): Decoded {
  return {
    t: timeAxis(tr.t0_s, tr.rate_hz, tr.n),
    dofs: tr.dofs,
    imu: rows(tr.imu_deg),
    opticalDofs: tr.optical_dofs ?? [],
    optical: tr.optical_deg ? rows(tr.optical_deg) : [],
  };
}

/** The recording's own headline error for a filter (what the slider changes). */
function recordingError(kind: string, m: Metrics | undefined): { label: string; value: number | null | undefined } {
  const h = headlineMetric(kind);
  if (!m || !h) return { label: "", value: null };
  return { label: h.short, value: (m as Record<string, number | null | undefined>)[h.field] };
}

export function Dashboard({ sessionId }: { sessionId: string }) {
  const [session, setSession] = useState<SessionInfo | null>(null);
  const [filters, setFilters] = useState<FilterInfo[]>([]);
  const [run, setRun] = useState<RunInfo | null>(null);
  const [result, setResult] = useState<RunResult | null>(null);
  const [error, setError] = useState<string | null>(null);
  const initial = useMemo(() => readViewState(window.location.hash), []);
  const [recording, setRecording] = useState<string>("");
  const [dof, setDof] = useState(initial.dof ?? "I_MCP_flex"); // one DoF, or "finger:I" for a whole finger
  const [runTraces, setRunTraces] = useState<Partial<Record<Algorithm, Decoded>>>({});
  const [tuned, setTuned] = useState<Partial<Record<Algorithm, { traces: Decoded; metrics: Metrics }>>>({});
  const [gains, setGains] = useState<Gains | null>(null);
  const [busy, setBusy] = useState<Partial<Record<Algorithm, boolean>>>({});
  const [tuneErr, setTuneErr] = useState<Partial<Record<Algorithm, string | null>>>({});
  const [t, setT] = useState(0);
  const [viewer, setViewer] = useState<ViewerAddress | null>(null);
  const [layout3d, setLayout3d] = useState<"side_by_side" | "overlay">("side_by_side");
  const [working, setWorking] = useState<RunInfo | null>(null);
  const [runsKnown, setRunsKnown] = useState(false); // the runs were read once: "no run yet" is true, not unknown
  const [exportFormat, setExportFormat] = useState<ExportFormat>("csv");
  const [exporting, setExporting] = useState(false);
  const exportingRef = useRef(false); // a second click before the re-render cannot start a second export
  const [reporting, setReporting] = useState<{ step: string; fraction: number } | null>(null);
  const reportingRef = useRef(false);
  const viewerRef = useRef<HTMLIFrameElement>(null);
  const method: JointMethod = run?.params.method ?? "anatomical"; // the joint angles on screen: the run's

  // ---- loading ---------------------------------------------------------------------------
  const loadRun = useCallback(async (): Promise<void> => {
    const { data: runs, error } = await api.GET("/api/sessions/{session_id}/runs", { params: { path: { session_id: sessionId } } });
    if (error) return setError(errorText(error));
    const pending = [...runs].reverse().find((r) => r.status === "queued" || r.status === "running");
    if (pending && !runs.some((r) => r.status === "done")) {
      // still being processed (e.g. the sample on first start): show its progress, then its result
      setWorking(pending);
      try {
        await followRun(pending.id, setWorking);
      } finally {
        setWorking(null);
      }
      return loadRun();
    }
    const last = [...runs].reverse().find((r) => r.status === "done") ?? null;
    setRun(last);
    setRunsKnown(true);
    if (last) {
      const { data, error } = await api.GET("/api/runs/{run_id}/result", { params: { path: { run_id: last.id } } });
      if (error) return setError(errorText(error));
      setResult(data);
    }
  }, [sessionId]);

  useEffect(() => {
    (async () => {
      // the session, the filters and the runs asked for at once (not one after the other)
      const running = loadRun();
      const [s, f] = await Promise.all([
        api.GET("/api/sessions/{session_id}", { params: { path: { session_id: sessionId } } }),
        serviceFilters(() => api.GET("/api/filters")),
      ]);
      if (s.error) return setError(errorText(s.error));
      setSession(s.data);
      const asked = s.data.recordings.find((r) => r.id === initial.recording);
      const rec = asked ?? s.data.recordings.find((r) => r.kind === "circular_pointing") ?? s.data.recordings.find((r) => r.has_vicon);
      setRecording(rec?.id ?? s.data.recordings[0].id);
      if (f) setFilters(f);
      await running;
    })();
  }, [sessionId, loadRun, initial]);

  // the run's gains, per filter: what the address's gains are told apart from
  const runGains = useMemo(() => {
    const g: Record<string, Record<string, number>> = {};
    if (result) for (const f of filters) {
      const p = result.algorithms[f.name]?.params ?? {};
      g[f.name] = Object.fromEntries(f.gains.map((s) => [s.name, typeof p[s.name] === "number" ? (p[s.name] as number) : s.default]));
    }
    return g;
  }, [result, filters]);

  // the view lives in the address (a reload or a shared link shows the same recording, DoF and gains)
  useEffect(() => {
    if (recording) {
      const tunedGains = gains && result ? gainsDiff(gains, runGains) : undefined;
      window.history.replaceState(null, "", viewHash(sessionId, { recording, dof, gains: tunedGains }));
    }
  }, [sessionId, recording, dof, gains, result, runGains]);

  // the gains start at the run's
  useEffect(() => {
    if (!result || !filters.length) return;
    const g = {} as Gains;
    for (const f of filters) {
      const p = result.algorithms[f.name]?.params ?? {};
      g[f.name] = Object.fromEntries(f.gains.map((s) => [s.name, typeof p[s.name] === "number" ? (p[s.name] as number) : s.default]));
    }
    setGains(g);
  }, [result, filters, recording]);

  const syncShown = useMemo(() => {
    const s = result?.sync?.[recording];
    return s ? syncText(s) : null;
  }, [result, recording]);
  const kind = session?.recordings.find((r) => r.id === recording)?.kind ?? "";
  const duration = session?.recordings.find((r) => r.id === recording)?.duration_s ?? 0;

  // the run's traces of the chosen recording; the viewer follows the recording
  useEffect(() => {
    if (!run || !recording) return;
    setTuned({});
    (async () => {
      const { data, error } = await api.GET("/api/runs/{run_id}/traces", { params: { path: { run_id: run.id }, query: { recording } } });
      if (error) return setError(errorText(error));
      setRunTraces(Object.fromEntries(Object.entries(data.filters).map(([k, v]) => [k, decode(v)])));
    })();
  }, [run, recording]);

  useEffect(() => {
    if (!run || !recording || !result) return;
    (async () => {
      const ov = Object.fromEntries(Object.entries(result.algorithms).map(([k, v]) => [k, v.params]));
      const { data, error } = await api.POST("/api/sessions/{session_id}/viewer", {
        params: { path: { session_id: sessionId } },
        body: {
          recording, t_s: 0, layout: layout3d, overrides: ov as never, method: run.params.method,
          filters: Object.keys(result.algorithms) as Algorithm[],
        },
      });
      if (error) return setError(errorText(error));
      setViewer({ url: data.url, socket: data.socket });
      setT(0);
    })();
    // layout changes go through PATCH below, not a re-open
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [run, recording, result, sessionId]);

  // ---- live tuning: per filter one request in flight, the newest gains next --------------------
  const tuners = useRef<Partial<Record<Algorithm, Coalesced<Record<string, number>>>>>({});
  useEffect(() => {
    const made: Partial<Record<Algorithm, Coalesced<Record<string, number>>>> = {};
    for (const f of filters) {
      const name = f.name;
      made[name] = coalesce(
        async (values: Record<string, number>, signal: AbortSignal) => {
          const { data, error } = await api.POST("/api/sessions/{session_id}/retune", {
            params: { path: { session_id: sessionId } },
            body: { filter: name, params: overrides(f.gains, values), recording, method },
            signal,
          });
          if (error) throw new Error(errorText(error));
          return data;
        },
        (data, _values, more) => {
          setTuned((x) => ({ ...x, [name]: { traces: decode(data.traces), metrics: data.metrics } }));
          setBusy((b) => ({ ...b, [name]: more }));
          setTuneErr((e) => ({ ...e, [name]: null }));
        },
        (err, _values, more) => {
          setBusy((b) => ({ ...b, [name]: more }));
          setTuneErr((e) => ({ ...e, [name]: err instanceof Error ? err.message : String(err) }));
        },
      );
    }
    tuners.current = made;
    return () => {
      Object.values(made).forEach((l) => l?.cancel());
      setBusy({}); // a cancelled request reports nothing
    };
  }, [filters, sessionId, recording, method]);

  // the session's viser server is only needed while its dashboard is open
  useEffect(() => () => {
    void api.DELETE("/api/sessions/{session_id}/viewer", { params: { path: { session_id: sessionId } } });
  }, [sessionId]);

  const changeGains = useCallback((name: Algorithm, values: Record<string, number>) => {
    setGains((g) => (g ? { ...g, [name]: values } : g));
    setBusy((b) => (b[name] ? b : { ...b, [name]: true })); // the busy mark in the same frame as the slider
    tuners.current[name]?.push(values);
  }, []);

  // gains named in the address (a shared link): tuned once, when the run's gains are on screen
  const pendingGains = useRef(initial.gains);
  useEffect(() => {
    const asked = pendingGains.current;
    if (!asked || !gains || !result || !Object.keys(tuners.current).length) return;
    pendingGains.current = undefined;
    for (const f of filters) {
      const want = asked[f.name];
      if (!want || !gains[f.name]) continue;
      const values = { ...gains[f.name] };
      for (const g of f.gains) if (typeof want[g.name] === "number") values[g.name] = want[g.name];
      if (gainsDiff({ x: values }, { x: gains[f.name] })) changeGains(f.name, values);
    }
  }, [gains, result, filters, changeGains]);

  // ---- the shared clock --------------------------------------------------------------------
  const seeker = useMemo(
    () => coalesce<number, unknown>((ts, signal) =>
      api.PATCH("/api/sessions/{session_id}/viewer", { params: { path: { session_id: sessionId } }, body: { t_s: ts }, signal }),
    () => {}),
    [sessionId],
  );
  const onTime = useCallback((ts: number) => {
    setT(ts);
    seeker.push(ts);
  }, [seeker]);
  const setLayout = async (l: "side_by_side" | "overlay") => {
    setLayout3d(l);
    await api.PATCH("/api/sessions/{session_id}/viewer", { params: { path: { session_id: sessionId } }, body: { layout: l } });
  };

  // ---- derived plot data (memoised: a tune call changes one filter's; only its plots redraw) ----
  const metrics = useMemo(() => {
    const m = {} as Record<Algorithm, Metrics>;
    if (result) for (const a of ALGORITHMS) if (result.algorithms[a]) m[a] = merged(result.algorithms[a].metrics, tuned[a]?.metrics);
    return m;
  }, [result, tuned]);
  const tunedNames = useMemo(() => Object.keys(tuned) as Algorithm[], [tuned]);
  const allDofs = useMemo(() => Object.values(runTraces).find((d) => d?.dofs.length)?.dofs ?? [], [runTraces]);
  const shownDofs = useMemo(() => chosenDofs(dof, allDofs), [dof, allDofs]);
  const rec = session?.recordings.find((r) => r.id === recording);
  // one angle range for every filter's plot (the run's traces and VICON; widened by a tuned trace)
  const rangeKey = useMemo(() => {
    const arrays: ArrayLike<number>[] = [];
    const series = [...Object.values(runTraces), ...Object.values(tuned).map((x) => x?.traces)];
    for (const d of series) {
      if (!d) continue;
      for (const x of shownDofs) {
        const j = d.dofs.indexOf(x);
        const k = d.opticalDofs.indexOf(x);
        if (j >= 0) arrays.push(d.imu[j]);
        if (k >= 0) arrays.push(d.optical[k]);
      }
    }
    const [lo, hi] = extent(arrays);
    return Number.isFinite(lo) ? niceRange(lo, hi).range.join(",") : "";
  }, [runTraces, tuned, shownDofs]);
  const yRange = useMemo(() => (rangeKey ? (rangeKey.split(",").map(Number) as [number, number]) : null), [rangeKey]);
  const rerun = async (how: JointMethod = method) => {
    if (!gains) return;
    const ov = Object.fromEntries(filters.map((f) => [f.name, overrides(f.gains, gains[f.name])]));
    const { data, error } = await api.POST("/api/sessions/{session_id}/runs", { params: { path: { session_id: sessionId } }, body: { overrides: ov as never, method: how } });
    if (error) return setError(errorText(error));
    setWorking(data);
    try {
      const end = await followRun(data.id, setWorking);
      if (end.status !== "done") return setError(`processing ${end.status}: ${end.error ?? ""}`);
      await loadRun();
    } catch (e) {
      setError(e instanceof Error ? e.message : String(e));
    } finally {
      setWorking(null);
    }
  };

  const gainsOnScreen = gains && filters.length ? gainsSummary(filters, gains) : "";
  const exportReport = async () => {
    if (!run || !session || !gains || reportingRef.current) return;
    reportingRef.current = true;
    try {
      let target = run;
      if (!sameGains(filters, gains, run.params.overrides as Record<string, Record<string, unknown>>)) {
        // the report is of a finished run: run the session at the gains on screen first — which
        // makes that run the one this session opens with, so the user is asked (#35: no change behind their back)
        if (!window.confirm(`The report is made of a finished run. Export at the gains on screen (${gainsOnScreen}) `
          + "re-runs the session at them first, and that run becomes the one this session opens with (the "
          + "current run stays in its history). Re-run and export?")) return;
        setReporting({ step: "re-running at the gains on screen", fraction: 0 });
        const ov = Object.fromEntries(filters.map((f) => [f.name, overrides(f.gains, gains[f.name])]));
        const { data, error } = await api.POST("/api/sessions/{session_id}/runs", {
          params: { path: { session_id: sessionId } }, body: { overrides: ov as never, method },
        });
        if (error) throw new Error(errorText(error));
        const end = await followRun(data.id, (r) => setReporting({ step: `re-running at the gains on screen: ${r.step}`, fraction: 0.9 * r.progress }));
        if (end.status !== "done") throw new Error(`The run at the gains on screen ${end.status}: ${end.error ?? "no reason given"}.`);
        target = end;
      }
      setReporting({ step: "downloading the report", fraction: 0.9 });
      await download(`/api/runs/${target.id}/report`, `handbench-${session.subject}.html`,
        (f) => setReporting({ step: "downloading the report", fraction: 0.9 + 0.1 * f }));
      if (target.id !== run.id) await loadRun(); // the screen now shows that run
    } catch (e) {
      setError(e instanceof Error ? e.message : String(e));
    } finally {
      reportingRef.current = false;
      setReporting(null);
    }
  };

  const exportAngles = async () => {
    if (!run || !session || exportingRef.current) return;
    exportingRef.current = true;
    setExporting(true);
    try {
      await downloadExport(sessionId, exportRequest(run, exportFormat), (d) => exportFileName(d, session.subject, exportFormat));
    } catch (e) {
      setError(e instanceof Error ? e.message : String(e));
    } finally {
      exportingRef.current = false;
      setExporting(false);
    }
  };

  const cursor = Math.round(t * 50) / 50; // the plots' cursor (a CSS transform, no plotly work) in 20 ms steps
  if (error && !session) return <main><p className="error" role="alert">{error}</p></main>;
  if (!session) return <main><p>Loading…</p></main>;
  return (
    <main className="dashboard">
      <header className="bar">
        <h1>Session {session.name ?? session.subject}{session.name && session.name !== session.subject && <small className="muted"> ({session.subject})</small>}</h1>
        <label>Recording{" "}
          <select value={recording} onChange={(e) => setRecording(e.target.value)} data-testid="recording">
            {session.recordings.map((r) => <option key={r.id} value={r.id}>{r.id} ({r.kind}, {r.duration_s.toFixed(0)} s)</option>)}
          </select>
        </label>
        <label>Joint{" "}
          <select value={dof} onChange={(e) => setDof(e.target.value)} data-testid="dof">
            {!allDofs.includes(dof) && !dof.startsWith("finger:") && <option value={dof}>{choiceLabel(dof)}</option>}
            {dofGroups(allDofs).map((g) => (
              <optgroup key={g.label} label={g.label}>
                {g.options.map((o) => <option key={o.value} value={o.value}>{o.label}</option>)}
              </optgroup>
            ))}
          </select>
        </label>
        {run && (
          <span className="export-report" title={`The session's report (Table II, figures, CPU time) at ${gainsOnScreen}`}>
            <button type="button" data-testid="export-report" disabled={!!reporting || !!working} aria-busy={!!reporting}
                    onClick={() => void exportReport()}>{reporting ? "Exporting report…" : "Export report (HTML)"}</button>
            <small className="report-gains" data-testid="report-gains" title={gainsOnScreen}> at {gainsOnScreen}</small>
          </span>
        )}
        {run && (
          <span className="export-angles" title="Every filter's and VICON's joint angles of the measured recordings, at the run's gains and method (docs/formats.md)">
            <select value={exportFormat} disabled={exporting} data-testid="export-format"
                    onChange={(e) => setExportFormat(e.target.value as ExportFormat)} aria-label="Export format">
              {(Object.keys(EXPORT_FORMATS) as ExportFormat[]).map((f) => <option key={f} value={f}>{EXPORT_FORMATS[f]}</option>)}
            </select>{" "}
            <button type="button" data-testid="export-angles" disabled={exporting} aria-busy={exporting}
                    onClick={() => void exportAngles()}>{exporting ? "Exporting angles…" : "Export angles"}</button>
            {exporting && <progress data-testid="export-busy" aria-label="building the export" />}
          </span>
        )}
        <label title="How joint angles are computed from the sensors' orientations; changing it re-runs the session">Joint angles{" "}
          <select value={method} disabled={!!working || !gains} data-testid="method"
                  onChange={(e) => void rerun(e.target.value as JointMethod)}>
            {(Object.keys(METHOD_LABELS) as JointMethod[]).map((m) => <option key={m} value={m}>{METHOD_LABELS[m]}</option>)}
          </select>
        </label>
        <button type="button" onClick={() => void rerun()} disabled={!!working || !gains}>Re-run every recording with these gains</button>
      </header>
      {working && <Progress label={`processing: ${working.step}`} fraction={working.progress} testId="rerun-progress" />}
      {reporting && <Progress label={reporting.step} fraction={reporting.fraction} testId="report-progress" />}
      {error && <p className="error" role="alert">{error}</p>}
      {rec?.imperfect && <p className="warning" data-testid="stream-warning">Glove stream: {rec.imperfect} (gaps shaded in the plots)</p>}
      {syncShown && (
        <p className={syncShown.hint ? "warning" : "muted"} data-testid="sync-quality">
          {syncShown.text}{syncShown.hint && <><br />{syncShown.hint}</>}
        </p>
      )}
      {!run && !working && runsKnown && (
        <p data-testid="no-run">This session has no finished run yet. <button type="button" onClick={() => void rerun()}>Process it</button></p>
      )}
      {run && result && gains && (
        <>
          <section className="gain-row">
            {filters.filter((f) => result.algorithms[f.name]).map((f) => (
              <GainPanel key={f.name} info={f} values={gains[f.name]} onChange={changeGains}
                busy={!!busy[f.name]} error={tuneErr[f.name] ?? null} />
            ))}
          </section>
          <section className="traces">
            {ALGORITHMS.filter((a) => result.algorithms[a]).map((a) => (
              <TracePanel key={a} algorithm={a} dofs={shownDofs} shown={tuned[a]?.traces ?? runTraces[a]}
                base={tuned[a] ? runTraces[a] : undefined} yRange={yRange} gaps={rec?.gaps} segments={rec?.segments}
                cursor={cursor} headline={recordingError(kind, metrics[a])} />
            ))}
          </section>
          <section className="viewer-row">
            <div className="viewer">
              <div className="bar">
                <h2>3D view</h2>
                <label><input type="radio" checked={layout3d === "side_by_side"} onChange={() => setLayout("side_by_side")} /> side by side</label>
                <label><input type="radio" checked={layout3d === "overlay"} onChange={() => setLayout("overlay")} /> overlaid</label>
                <button type="button" className="fullscreen" data-testid="viewer-fullscreen" disabled={!viewer}
                        onClick={() => void viewerRef.current?.requestFullscreen()}>Fullscreen</button>
              </div>
              {viewer && <iframe ref={viewerRef} title="3D hands" src={viewerUrl(viewer)} data-testid="viewer"
                sandbox="allow-scripts" allow="fullscreen" allowFullScreen />}
              <Timeline duration={duration} t={t} onTime={onTime} />
            </div>
            <TableII result={result} metrics={metrics} tunedFor={tunedNames} />
          </section>
          <Figures metrics={metrics} />
        </>
      )}
    </main>
  );
}

/** One filter's joint-angle plot and its numbers; redrawn only when its own data change. */
const TracePanel = memo(function TracePanel({ algorithm, dofs, shown, base, yRange, gaps, segments, cursor, headline }: {
  algorithm: Algorithm; dofs: string[]; shown?: Decoded; base?: Decoded; yRange: [number, number] | null;
  gaps?: number[][]; segments?: Segment[]; cursor: number; headline: { label: string; value: number | null | undefined };
}) {
  const drawn = useMemo(() => (shown && dofs.length
    ? traceFigure({ label: LABELS[algorithm], color: COLORS[algorithm], dofs, shown, base, yRange, gaps, segments })
    : { fig: { data: [], layout: {} }, rmse: [] as number[] }), [algorithm, dofs, shown, base, yRange, gaps, segments]);
  const rmse = drawn.rmse.filter(Number.isFinite);
  const note = shown ? opticalNote(dofs, shown.opticalDofs, drawn.rmse) : null;
  return (
    <div className="trace">
      <Plot fig={drawn.fig} testId={`trace-${algorithm}`} cursor={cursor} height={dofs.length > 1 ? 170 + 110 * dofs.length : 280} />
      <p className="num">
        <span data-testid={`dof-rmse-${algorithm}`}>
          {!rmse.length ? note : dofs.length === 1 ? `RMSE ${fmt(drawn.rmse[0])}°` : `RMSE ${drawn.rmse.map((r) => fmt(r)).join(" / ")}°`}
          {rmse.length > 0 && note ? ` · ${note}` : ""}
        </span>
        {headline.label && <> · <span data-testid={`rec-error-${algorithm}`}>{headline.label} {fmt(headline.value)}°</span></>}
      </p>
    </div>
  );
});

/** A figure whose value did not change keeps its identity (its plot is not redrawn). */
function useStableFigure(fig: Figure): Figure {
  const key = JSON.stringify(fig);
  return useMemo(() => JSON.parse(key) as Figure, [key]);
}

/** The paper's figures (Figs. 4–8) of this session; each redrawn only when its own numbers change,
 *  after the tuned filter's own plot (deferred: the trace a slider moves is drawn first). */
const Figures = memo(function Figures({ metrics }: { metrics: Record<Algorithm, Metrics> }) {
  const dof = useStableFigure(dofErrors(metrics));
  const pose = useStableFigure(poseErrors(metrics));
  const flat = useStableFigure(repeatability(metrics, "flat"));
  const clenched = useStableFigure(repeatability(metrics, "clenched"));
  const pointing = useStableFigure(pointingRmse(metrics));
  return (
    <section className="figs">
      <Plot fig={dof} testId="fig-dof-errors" deferred />
      <Plot fig={pose} testId="fig-pose-errors" deferred />
      <Plot fig={flat} testId="fig-repeat-flat" deferred />
      <Plot fig={clenched} testId="fig-repeat-clenched" deferred />
      <Plot fig={pointing} testId="fig-pointing" deferred />
    </section>
  );
});

const TableII = memo(function TableII({ result, metrics, tunedFor }: { result: RunResult; metrics: Record<Algorithm, Metrics>; tunedFor: Algorithm[] }) {
  const algos = ALGORITHMS.filter((a) => result.algorithms[a]);
  return (
    <table className="table-ii" data-testid="table-ii">
      <caption>Table II, this session {tunedFor.length > 0 && <small>(* from the tuned recording)</small>}</caption>
      <thead><tr><th>Characteristic</th>{algos.map((a) => <th key={a} style={{ color: COLORS[a] }}>{LABELS[a]}</th>)}</tr></thead>
      <tbody>
        {TABLE_II.map((row) => (
          <tr key={row.field}>
            <td>{row.label}</td>
            {algos.map((a) => {
              const run = result.algorithms[a].table_ii[row.field];
              const now = (metrics[a] as Record<string, unknown>)[row.field] as number | null | undefined;
              const changed = now !== undefined && now !== null && run !== null && run !== undefined && Math.abs(now - run) > 1e-12;
              return <td key={a} className="num">{fmt(now ?? run, row.digits)}{changed ? "*" : ""}</td>;
            })}
          </tr>
        ))}
      </tbody>
    </table>
  );
});
