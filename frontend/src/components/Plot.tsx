import Plotly from "plotly.js-dist-min";
import { memo, useEffect, useRef } from "react";
import type { Figure } from "../lib/figures";

const CONFIG = { responsive: true, displaylogo: false };

function cursorShape(x: number) {
  return { type: "line", xref: "x", yref: "paper", x0: x, x1: x, y0: 0, y1: 1, line: { color: "#444", width: 1, dash: "dot" } };
}

/** A plotly figure, redrawn (Plotly.react) only when `fig` or `height` is a new value — keep them
 *  memoised.  `cursor` (x, seconds) is the shared timeline's vertical line: moving it relayouts that
 *  one shape, never the data. */
export const Plot = memo(function Plot({ fig, testId, cursor, height = 320, deferred = false }: {
  fig: Figure; testId: string; cursor?: number | null; height?: number;
  /** draw after the browser has painted what else changed (a figure beside the one the user moves) */
  deferred?: boolean;
}) {
  const ref = useRef<HTMLDivElement>(null);
  const drawn = useRef(false);
  const at = useRef<number | null | undefined>(cursor);
  const withCursor = cursor !== undefined;
  useEffect(() => {
    at.current = cursor;
    if (!drawn.current || cursor === undefined || cursor === null) return;
    const k = ((fig.layout as { shapes?: object[] }).shapes ?? []).length; // the cursor is the last shape
    void Plotly.relayout(ref.current!, { [`shapes[${k}].x0`]: cursor, [`shapes[${k}].x1`]: cursor });
    // only the cursor (declared first: a new figure drawn in the same commit takes it from `at`)
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [cursor]);
  useEffect(() => {
    const el = ref.current!;
    const own = ((fig.layout as { shapes?: object[] }).shapes ?? []) as object[];
    const shapes = withCursor ? [...own, cursorShape(at.current ?? 0)] : own;
    const draw = () => void Plotly.react(el, fig.data, { ...fig.layout, height, autosize: true, shapes }, CONFIG).then(() => {
      drawn.current = true;
    });
    if (!deferred || !drawn.current) return draw();
    const id = setTimeout(draw, 60); // after the next frame: the tuned trace is on screen first
    return () => clearTimeout(id);
  }, [fig, height, withCursor, deferred]);
  useEffect(() => {
    const el = ref.current!;
    return () => Plotly.purge(el);
  }, []);
  return <div ref={ref} className="plot" data-testid={testId} />;
});
