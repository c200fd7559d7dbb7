import type PlotlyModule from "plotly.js-cartesian-dist-min";
import { memo, useCallback, useEffect, useRef } from "react";
import type { Figure } from "../lib/figures";
import { onFixedAxes, redrawFor, snapshot } from "../lib/plotdiff";

// plotly loaded beside the app, not before it: the page renders and asks the service for its data
// while plotly's chunk downloads and evaluates (≈ 1.5 MB of script: seconds on a loaded 2-core
// machine, during which a static import kept the whole app from starting).
type Plotly = typeof PlotlyModule;
let loading: Promise<Plotly> | null = null;
let loaded: Plotly | null = null;
export function loadPlotly(): Promise<Plotly> {
  loading ??= import("plotly.js-cartesian-dist-min").then((m) => (loaded = m.default));
  return loading;
}
void loadPlotly();

const CONFIG = { responsive: true, displaylogo: false };

/** Plotly's own drawn state of a plot (read, never written): the x axis' linear→pixel map and
 *  the plot area's box, to place the cursor without a relayout. */
type Drawn = HTMLDivElement & {
  _fullLayout?: { xaxis?: { l2p: (v: number) => number; _offset: number; _length: number }; _size?: { t: number; h: number } };
  on?: (event: string, fn: () => void) => void;
};

/** A plotly figure, redrawn (Plotly.react) only when `fig` or `height` is a new value — keep them
 *  memoised.  `cursor` (x, seconds) is the shared timeline's vertical line: an element over the
 *  plot moved by a CSS transform (no plotly work: playback moves it every frame), placed from the
 *  x axis plotly drew and placed again after every redraw (zoom, pan, resize, new data). */
export const Plot = memo(function Plot({ fig, testId, cursor, height = 320, deferred = false }: {
  fig: Figure; testId: string; cursor?: number | null; height?: number;
  /** draw after the browser has painted what else changed (a figure beside the one the user moves) */
  deferred?: boolean;
}) {
  const ref = useRef<Drawn>(null);
  const line = useRef<HTMLDivElement>(null);
  const at = useRef<number | null | undefined>(cursor);
  at.current = cursor;
  const place = useCallback(() => {
    const el = ref.current, c = line.current;
    if (!el || !c) return;
    const ax = el._fullLayout?.xaxis, box = el._fullLayout?._size, x = at.current;
    const px = ax && box && x !== undefined && x !== null ? ax._offset + ax.l2p(x) : NaN;
    if (!ax || !box || !(px >= ax._offset && px <= ax._offset + ax._length)) {
      c.style.display = "none";
      return;
    }
    c.style.display = "block";
    c.style.top = `${box.t}px`;
    c.style.height = `${box.h}px`;
    c.style.transform = `translateX(${px}px)`;
  }, []);
  useEffect(place, [cursor, place]);
  const drawn = useRef(false);
  const shown = useRef<{ data: object[]; layout: object } | null>(null); // the figure on screen
  useEffect(() => {
    const el = ref.current!;
    let live = true;
    const redraw = (P: Plotly) => {
      const layout = { ...fig.layout, height, autosize: true };
      const how = redrawFor(shown.current, { data: fig.data, layout });
      shown.current = snapshot({ data: fig.data, layout }); // as given: plotly edits what it is given
      if (how.kind === "none") return Promise.resolve(el);
      if (how.kind === "restyle" && onFixedAxes({ data: fig.data, layout }, how.traces)) {
        // a tune's new series alone, on axes with ranges of their own: moved by a zero-length
        // animation without a redraw — plotly recomputes and redraws those traces only, not the
        // axes, legend and annotations a restyle redraws (Chromium, the sample: 13 ms vs 41 ms)
        // (plotly rejects an animation's promise, with no reason, when a newer one interrupts it:
        // the newer one shows the newer series, so that is no error)
        return P.animate(el, { data: how.y.map((y) => ({ y })), traces: how.traces },
          { transition: { duration: 0 }, frame: { duration: 0, redraw: false }, mode: "immediate" })
          .then(() => el, () => null);
      }
      // autoranged axes follow new values: a restyle of those y (the rest of the layout as drawn)
      if (how.kind === "restyle") return P.restyle(el, { y: how.y }, how.traces);
      return P.react(el, fig.data, layout, CONFIG);
    };
    const draw = () => void loadPlotly().then((P) => live && redraw(P)).then((ok) => {
      if (!ok) return; // unmounted or redrawn meanwhile
      if (!drawn.current) el.on?.("plotly_afterplot", place);
      drawn.current = true;
      place();
    });
    if (!deferred || !drawn.current) {
      draw();
      return () => { live = false; };
    }
    const id = setTimeout(draw, 60); // after the next frame: the tuned trace is on screen first
    return () => {
      live = false;
      clearTimeout(id);
    };
  }, [fig, height, deferred, place]);
  useEffect(() => {
    const el = ref.current!;
    return () => loaded?.purge(el);
  }, []);
  return (
    <div className="plot-box">
      <div ref={ref} className="plot" data-testid={testId} />
      {cursor !== undefined && <div ref={line} className="plot-cursor" data-testid={`${testId}-cursor`} />}
    </div>
  );
});
