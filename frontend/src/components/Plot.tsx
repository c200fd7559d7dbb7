import Plotly from "plotly.js-dist-min";
import { useEffect, useRef } from "react";
import type { Figure } from "../lib/figures";

/** A plotly figure; `cursor` (x, seconds) draws the shared timeline's vertical line. */
export function Plot({ fig, testId, cursor, height = 320 }: { fig: Figure; testId: string; cursor?: number | null; height?: number }) {
  const ref = useRef<HTMLDivElement>(null);
  useEffect(() => {
    const el = ref.current!;
    const shapes =
      cursor === null || cursor === undefined
        ? []
        : [{ type: "line", xref: "x", yref: "paper", x0: cursor, x1: cursor, y0: 0, y1: 1, line: { color: "#444", width: 1, dash: "dot" } }];
    void Plotly.react(el, fig.data, { ...fig.layout, height, autosize: true, shapes }, { responsive: true, displaylogo: false });
  }, [fig, cursor, height]);
  useEffect(() => {
    const el = ref.current!;
    return () => Plotly.purge(el);
  }, []);
  return <div ref={ref} className="plot" data-testid={testId} />;
}
