import { useEffect, useRef, useState } from "react";

/** The shared clock: play, pause, seek, speed, loop between in and out points.  The 3D view and
 *  the plots' cursors both follow `t`. */
export function Timeline({ duration, t, onTime }: { duration: number; t: number; onTime: (t: number) => void }) {
  const [playing, setPlaying] = useState(false);
  const [speed, setSpeed] = useState(1);
  const [inPt, setIn] = useState(0);
  const [outPt, setOut] = useState(duration);
  const [loop, setLoop] = useState(true);
  const state = useRef({ t, speed, inPt, outPt, loop });
  state.current = { t, speed, inPt, outPt, loop };
  useEffect(() => setOut(duration), [duration]);
  useEffect(() => {
    if (!playing) return;
    let last = performance.now();
    let raf = 0;
    const step = (now: number) => {
      const s = state.current;
      let next = s.t + ((now - last) / 1000) * s.speed;
      last = now;
      if (next >= s.outPt) {
        if (s.loop) next = s.inPt;
        else {
          next = s.outPt;
          setPlaying(false);
        }
      }
      onTime(next);
      raf = requestAnimationFrame(step);
    };
    raf = requestAnimationFrame(step);
    return () => cancelAnimationFrame(raf);
  }, [playing, onTime]);
  return (
    <div className="timeline" data-testid="timeline">
      <button type="button" onClick={() => setPlaying(!playing)} aria-pressed={playing}>{playing ? "Pause" : "Play"}</button>
      <input type="range" aria-label="time" min={0} max={duration} step={0.01} value={t} data-testid="seek"
        onChange={(e) => onTime(Number(e.target.value))} />
      <span className="num" data-testid="time">{t.toFixed(2)} s</span>
      <label>speed
        <select value={speed} onChange={(e) => setSpeed(Number(e.target.value))}>
          {[0.25, 0.5, 1, 2, 4].map((s) => <option key={s} value={s}>{s}×</option>)}
        </select>
      </label>
      <label>in <input type="number" className="num" min={0} max={duration} step={0.1} value={inPt} onChange={(e) => setIn(Number(e.target.value))} /></label>
      <label>out <input type="number" className="num" min={0} max={duration} step={0.1} value={outPt} onChange={(e) => setOut(Number(e.target.value))} /></label>
      <label><input type="checkbox" checked={loop} onChange={(e) => setLoop(e.target.checked)} /> loop</label>
    </div>
  );
}
