import { memo, useState } from "react";
import type { FilterInfo } from "../api/client";
import { COLORS } from "../lib/algorithms";
import { fromSlider, parseGain, STEPS, toSlider, type GainSpec } from "../lib/gains";

/** One filter's gains: a slider and a numeric field each, units shown, "paper defaults" to reset. */
export const GainPanel = memo(function GainPanel({
  info,
  values,
  onChange,
  busy,
  error,
}: {
  info: FilterInfo;
  values: Record<string, number>;
  onChange: (filter: FilterInfo["name"], values: Record<string, number>) => void;
  busy: boolean;
  error: string | null;
}) {
  const reset = () => onChange(info.name, Object.fromEntries(info.gains.map((g) => [g.name, g.default])));
  return (
    <fieldset className="gains" style={{ borderColor: COLORS[info.name] }} data-testid={`gains-${info.name}`}>
      <legend style={{ color: COLORS[info.name] }}>
        {info.label} {busy && <span className="spinner" aria-label="recomputing">⟳</span>}
      </legend>
      {info.gains.map((g) => (
        <GainRow key={g.name} filter={info.name} spec={g} value={values[g.name] ?? g.default}
          onChange={(v) => onChange(info.name, { ...values, [g.name]: v })} />
      ))}
      <button type="button" onClick={reset}>Paper defaults</button>
      {error && <p className="error" role="alert">{error}</p>}
    </fieldset>
  );
});

function GainRow({ filter, spec, value, onChange }: { filter: string; spec: GainSpec; value: number; onChange: (v: number) => void }) {
  const [text, setText] = useState<string | null>(null);
  const [problem, setProblem] = useState<string | null>(null);
  const id = `gain-${filter}-${spec.name}`;
  const commit = () => {
    if (text === null) return;
    const v = parseGain(spec, text);
    if (typeof v === "string") setProblem(v);
    else {
      setProblem(null);
      onChange(v);
    }
    setText(null);
  };
  return (
    <div className="gain">
      <label htmlFor={id}>
        {spec.label} {spec.unit && <span className="unit">[{spec.unit}]</span>}
        {value === spec.default && <span className="paper"> paper</span>}
      </label>
      <input id={id} type="range" min={0} max={STEPS} step={1} value={toSlider(spec, value)}
        aria-valuetext={`${value} ${spec.unit}`} data-testid={`slider-${filter}-${spec.name}`}
        onChange={(e) => onChange(fromSlider(spec, Number(e.target.value)))} />
      <input type="text" inputMode="decimal" aria-label={`${spec.label} value`} className="num"
        data-testid={`value-${filter}-${spec.name}`} value={text ?? String(value)}
        onChange={(e) => setText(e.target.value)} onBlur={commit}
        onKeyDown={(e) => e.key === "Enter" && commit()} />
      {problem && <span className="error" role="alert">{problem}</span>}
    </div>
  );
}
