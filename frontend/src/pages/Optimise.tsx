import { useEffect, useState } from "react";
import { api, download, errorText, type Schemas, type StudyInfo } from "../api/client";
import { Plot } from "../components/Plot";
import { Progress } from "../components/Progress";
import { ALGORITHMS, LABELS } from "../lib/algorithms";
import { fmt } from "../lib/figures";
import { settle } from "../lib/poll";

type Info = Schemas["OptimisationInfo"];
type Result = Schemas["OptimisationResult"];

const gains = (p: Record<string, unknown>) =>
  Object.entries(p).map(([k, v]) => `${k} = ${Number(v).toPrecision(3)}`).join(", ");

/** A study's gain optimisation: start it (objective, weight), follow its progress, see the
 *  paper / tuned / cross-validated errors, the error surfaces and Table II at both gains. */
export function Optimise({ study }: { study: StudyInfo }) {
  const [objective, setObjective] = useState<"static_dof" | "pointing_rmse" | "mix">("static_dof");
  const [weight, setWeight] = useState(0.5);
  const [info, setInfo] = useState<Info | null>(null);
  const [result, setResult] = useState<Result | null>(null);
  const [error, setError] = useState<string | null>(null);

  const follow = async (start: Info) => {
    setInfo(start);
    const cur = await settle(start, async () => (await api.GET("/api/optimisations/{optimisation_id}",
      { params: { path: { optimisation_id: start.id } } })).data, setInfo, 700);
    if (!cur) return;
    if (cur.status !== "done") return setError(`optimisation ${cur.status}: ${cur.error ?? ""}`);
    const { data, error } = await api.GET("/api/optimisations/{optimisation_id}/result", { params: { path: { optimisation_id: cur.id } } });
    if (error) return setError(errorText(error));
    setResult(data);
  };

  useEffect(() => {
    setResult(null);
    setInfo(null);
    (async () => {
      const { data } = await api.GET("/api/studies/{study_id}/optimisations", { params: { path: { study_id: study.id } } });
      const last = data?.[data.length - 1];
      if (last) await follow(last);
    })();
  }, [study.id]);

  const start = async () => {
    setError(null);
    setResult(null);
    const { data, error } = await api.POST("/api/studies/{study_id}/optimisations", {
      params: { path: { study_id: study.id } },
      body: { objective, weight, filters: study.params.filters },
    });
    if (error) return setError(errorText(error));
    await follow(data);
  };

  const running = info && (info.status === "queued" || info.status === "running");
  return (
    <section className="optimise" data-testid="optimise">
      <h2>Gain optimisation — {study.name}</h2>
      <p>A grid over each filter's gains, a local refinement and leave-one-subject-out cross-validation: the CV
        error is what the chosen gains should give on a new subject.</p>
      <div className="bar">
        <label>Objective{" "}
          <select value={objective} onChange={(e) => setObjective(e.target.value as typeof objective)}>
            <option value="static_dof">static DoF error</option>
            <option value="pointing_rmse">pointing RMSE</option>
            <option value="mix">weighted mix</option>
          </select>
        </label>
        {objective === "mix" && (
          <label>weight of the static error{" "}
            <input type="number" className="num" min={0} max={1} step={0.05} value={weight} onChange={(e) => setWeight(Number(e.target.value))} />
          </label>
        )}
        <button type="button" onClick={start} disabled={!!running}>Optimise gains</button>
        {info?.status === "done" && (
          <button type="button" onClick={() => download(`/api/optimisations/${info.id}/report`, `handbench-tuning-${study.name}.html`).catch((e) => setError(String(e.message ?? e)))}>
            Export the optimisation report
          </button>
        )}
      </div>
      {running && info && <Progress label={`optimising: ${info.step}`} fraction={info.progress} testId="optimise-progress" />}
      {error && <p className="error" role="alert">{error}</p>}
      {result && (
        <>
          <table className="list" data-testid="optimise-table">
            <thead><tr><th>Filter</th><th>paper error (°)</th><th>paper gains</th><th>tuned, in-sample (°)</th><th>tuned gains</th><th>cross-validated (°)</th><th>points</th><th>note</th></tr></thead>
            <tbody>
              {ALGORITHMS.filter((a) => result.filters[a]).map((a) => {
                const r = result.filters[a];
                return (
                  <tr key={a}>
                    <td>{LABELS[a]}</td>
                    <td className="num">{fmt(r.paper.error_deg as number)}</td><td>{gains(r.paper.params as Record<string, unknown>)}</td>
                    <td className="num">{fmt(r.in_sample.error_deg as number)}</td><td>{gains(r.in_sample.params as Record<string, unknown>)}</td>
                    <td className="num">{fmt(r.cv.error_deg as number)}</td><td className="num">{r.n_points}</td>
                    <td className="warning" data-testid={`optimise-warning-${a}`}>{(r.warnings ?? []).join(" ")}</td>
                  </tr>
                );
              })}
            </tbody>
          </table>
          <div className="figs">
            {Object.entries(result.figures).map(([k, f]) => <Plot key={k} fig={f as never} testId={`fig-${k}`} height={380} />)}
          </div>
          <table className="table-ii">
            <caption>Table II at the paper's and the tuned gains</caption>
            <thead><tr><th>Characteristic</th>{result.table_ii_paper[0]?.cells.map((_, i) => <th key={i} colSpan={2}>{LABELS[Object.keys(result.filters)[i]] ?? ""}</th>)}</tr></thead>
            <tbody>
              {result.table_ii_paper.map((row, k) => (
                <tr key={row.field}>
                  <td>{row.label}</td>
                  {row.cells.map((c, i) => [
                    <td key={`p${i}`} className="num" title="paper gains">{c}</td>,
                    <td key={`t${i}`} className="num" title="tuned gains"><b>{result.table_ii_tuned[k].cells[i]}</b></td>,
                  ])}
                </tr>
              ))}
            </tbody>
          </table>
          <p className="muted">In each pair: paper gains, then <b>tuned</b> gains.</p>
        </>
      )}
    </section>
  );
}
