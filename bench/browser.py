"""Live tuning as a user feels it: Debian's Chromium (software WebGL, as on this machine) on the
sample session's dashboard with the 3D view open, driven by Playwright.

For each filter, ≥ 10 single slider moves (keyboard, one step each, spaced so that each is
answered before the next) and one 2 s mouse drag across its first gain's slider.  A move's latency
is from the input event (the event's own timestamp) to the first animation frame after the tuned
filter's plot was redrawn with new data; a drag's from the pointer's release to the frame after
the last redraw.  Also printed: the first move after the service started (its kernels cold or
loaded), the longest main-thread task seen during the moves (PerformanceObserver ``longtask``),
how many *other* plots were redrawn per move (should be none but the tuned filter's bar charts
whose metric changed), and the page's frame rate with the 3D view open, idle and playing.

    .venv/bin/python bench/browser.py [--moves 10] [--filters madgwick,gncf,ekf]

Targets (issue #17): p95 ≤ 150 ms for Madgwick and GN+CF, ≤ 250 ms for EKF; a drag's last value
shown ≤ 300 ms after release; ≥ 30 fps.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# Chromium as it sets itself up on a machine without a GPU (software compositing), WebGL allowed on
# its software rasteriser (SwiftShader: without the flag a GPU-less Chromium refuses WebGL).
# ``--gpu-compositing`` forces the compositor onto SwiftShader's GL as well, as the UI tests do —
# a slower set-up here: every frame then composites the whole window in software GL
# (SkiaOutputSurface SwapBuffers 60–280 ms a frame in a trace on this machine).
BASE_ARGS = ["--no-sandbox", "--enable-unsafe-swiftshader", "--no-first-run", "--disable-background-networking",
             "--disable-component-update"]
GPU_COMPOSITING_ARGS = ["--use-gl=angle", "--use-angle=swiftshader"]
TARGET_MS = {"madgwick": 150.0, "gncf": 150.0, "ekf": 250.0, "vqf": 250.0}

# In the page: every plot's redraws (plotly_afterplot) with their times, the long tasks, the
# inputs' timestamps and a frame counter.
INSTRUMENT = """() => {
  const w = window;
  if (w.__hb) return;
  w.__hb = { draws: [], tasks: [], inputs: [], frames: 0 };
  new PerformanceObserver((l) => { for (const e of l.getEntries()) w.__hb.tasks.push([e.startTime, e.duration]); })
    .observe({ type: 'longtask', buffered: false });
  for (const ev of ['input', 'pointerup']) document.addEventListener(ev, (e) => w.__hb.inputs.push([ev, e.timeStamp]), true);
  const hook = () => document.querySelectorAll('.plot').forEach((el) => {
    if (el.__hbHooked || !el.on) return;
    el.__hbHooked = true;
    const drawn = () => w.__hb.draws.push([el.dataset.testid, performance.now()]);
    el.on('plotly_afterplot', drawn);
    el.on('plotly_animated', drawn);  // a tune's new series: moved without a redraw (Plot.tsx)
  });
  hook(); setInterval(hook, 200);
  const tick = () => { w.__hb.frames++; requestAnimationFrame(tick); }; requestAnimationFrame(tick);
}"""

# The frame after the tuned plot's newest redraw that follows `since` (ms), once its data changed.
SHOWN = """([testid, since, before]) => new Promise((resolve) => {
  const w = window;
  const check = () => {
    const el = document.querySelector(`[data-testid=${testid}]`);
    const d = w.__hb.draws.filter(([id, t]) => id === testid && t > since);
    const tr = (el.data || []).find((x) => x.meta === 'imu') || (el.data || [])[1] || (el.data || [])[0];
    const now = tr ? Array.from(tr.y.slice(0, 2000)).join(',') : '';
    if (d.length && now !== before) requestAnimationFrame(() => resolve([d[d.length - 1][1], performance.now()]));
    else setTimeout(check, 5);
  };
  check();
})"""

SNAPSHOT = """(testid) => { const el = document.querySelector(`[data-testid=${testid}]`);
  const tr = (el.data || []).find((x) => x.meta === 'imu') || (el.data || [])[1] || (el.data || [])[0];
  return tr ? Array.from(tr.y.slice(0, 2000)).join(',') : ''; }"""


def wait_health(base: str, proc: subprocess.Popen, timeout: float = 900) -> float:
    t0 = time.time()
    while True:
        try:
            if httpx.get(f"{base}/api/health", timeout=1).json().get("ready"):  # kernels compiled
                return time.time() - t0
        except httpx.HTTPError:
            pass
        if time.time() - t0 > timeout or proc.poll() is not None:
            raise SystemExit("the service did not start")
        time.sleep(0.1)


def wait_sample_processed(base: str) -> str:
    t0 = time.time()
    while time.time() - t0 < 600:
        sessions = httpx.get(f"{base}/api/sessions").json()
        if sessions:
            sid = sessions[0]["id"]
            runs = httpx.get(f"{base}/api/sessions/{sid}/runs").json()
            if any(r["status"] == "done" for r in runs):
                return sid
        time.sleep(0.5)
    raise SystemExit("the sample session was not processed")


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, round(q * (len(xs) - 1)))]


COUNT_FRAMES = "() => { if (window.__frames !== undefined) return; window.__frames = 0;" \
    " const t = () => { window.__frames++; requestAnimationFrame(t); }; requestAnimationFrame(t); }"


def fps(page, view, seconds: float = 3.0) -> tuple[float, float]:
    """Frames per second of the dashboard's page and of the 3D view's (its own frame, sandboxed: a
    process of its own, so the two differ)."""
    f0, v0 = page.evaluate("() => window.__hb.frames"), view.evaluate("() => window.__frames")
    time.sleep(seconds)
    return ((page.evaluate("() => window.__hb.frames") - f0) / seconds,
            (view.evaluate("() => window.__frames") - v0) / seconds)


def one_move(page, filt: str, key: str = "ArrowRight") -> tuple[float, float, list[str], float]:
    """(latency ms, longest task ms during it, other plots redrawn, the request's round trip ms)."""
    testid = f"trace-{filt}"
    before = page.evaluate(SNAPSHOT, testid)
    n_inputs = page.evaluate("() => window.__hb.inputs.length")
    page.keyboard.press(key)
    page.wait_for_function("(n) => window.__hb.inputs.length > n", arg=n_inputs)
    t_in = page.evaluate("(n) => window.__hb.inputs[n][1]", n_inputs)
    drawn, shown = page.evaluate(SHOWN, [testid, t_in, before])
    time.sleep(0.25)  # let the rest of the change settle (other redraws, if any, are counted)
    tasks = page.evaluate("([a, b]) => window.__hb.tasks.filter(([s, d]) => s + d > a && s < b).map(([s, d]) => d)",
                          [t_in, shown + 250])
    net = page.evaluate("""(a) => performance.getEntriesByType('resource')
        .filter((e) => e.name.includes('/retune') && e.startTime >= a).map((e) => e.responseEnd - e.startTime)""", t_in)
    others = page.evaluate("([a, me]) => [...new Set(window.__hb.draws.filter(([id, t]) => t > a && id !== me)"
                           ".map(([id]) => id))]", [t_in, testid])
    return shown - t_in, max(tasks, default=0.0), others, (net[-1] if net else float("nan"))


def drag(page, filt: str, gain: str, seconds: float = 2.0, steps: int = 40) -> float:
    """A mouse drag across a third of the slider in `seconds`; ms from release to the last redraw shown."""
    testid = f"trace-{filt}"
    box = page.get_by_test_id(f"slider-{filt}-{gain}").bounding_box()
    y = box["y"] + box["height"] / 2
    x0, x1 = box["x"] + box["width"] * 0.3, box["x"] + box["width"] * 0.6
    page.mouse.move(x0, y)
    page.mouse.down()
    for i in range(1, steps + 1):
        page.mouse.move(x0 + (x1 - x0) * i / steps, y)
        time.sleep(seconds / steps)
    n = page.evaluate("() => window.__hb.inputs.length")
    page.mouse.up()
    page.wait_for_function("(n) => window.__hb.inputs.slice(n).some(([e]) => e === 'pointerup')", arg=n)
    t_up = page.evaluate("(n) => window.__hb.inputs.slice(n).find(([e]) => e === 'pointerup')[1]", n)
    # settled: no redraw of the tuned plot for 1.5 s and no busy mark
    while True:
        time.sleep(0.3)
        last = page.evaluate("(id) => Math.max(0, ...window.__hb.draws.filter(([i]) => i === id).map(([, t]) => t))", testid)
        now = page.evaluate("() => performance.now()")
        busy = page.locator(f"[data-testid=gains-{filt}] .spinner").count()
        if now - last > 1500 and not busy:
            break
    return max(0.0, last - t_up)  # 0: the last value was already shown when the pointer let go


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--moves", type=int, default=10)
    ap.add_argument("--filters", default="madgwick,gncf,ekf")
    ap.add_argument("--gpu-compositing", action="store_true",
                    help="composite on SwiftShader's GL too (--use-gl=angle --use-angle=swiftshader, as the UI tests)")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    filters = args.filters.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        port = int(os.environ.get("HANDBENCH_BENCH_PORT", "0")) or __import__("socket").create_server(("127.0.0.1", 0)).getsockname()[1]
        base = f"http://127.0.0.1:{port}"
        t_start = time.time()
        proc = subprocess.Popen([sys.executable, "-m", "handbench.cli", "serve", "--port", str(port),
                                 "--data-dir", str(Path(tmp) / "data")],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            ready_s = wait_health(base, proc)
            sid = wait_sample_processed(base)
            print(f"service ready (live kernels compiled or loaded) after {ready_s:.1f} s; sample processed after "
                  f"{time.time() - t_start:.1f} s")
            gains = {f["name"]: f["gains"][0]["name"] for f in httpx.get(f"{base}/api/filters").json()}
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=CHROMIUM,
                                             args=BASE_ARGS + (GPU_COMPOSITING_ARGS if args.gpu_compositing else []))
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                errors: list[str] = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                t0 = time.time()
                page.goto(f"{base}/#/session/{sid}")
                page.wait_for_function("() => { const e = document.querySelector('[data-testid=trace-madgwick]');"
                                       " return e && e.data && e.data.length >= 2; }", timeout=120000)
                load_s = time.time() - t0
                page.frame_locator("[data-testid=viewer]").get_by_text("Connected").wait_for(timeout=60000)
                page.evaluate(INSTRUMENT)
                renderer = page.frame_locator("[data-testid=viewer]").locator("canvas").first.evaluate(
                    "(c) => { const g = c.getContext('webgl2') || c.getContext('webgl');"
                    " const i = g && g.getExtension('WEBGL_debug_renderer_info');"
                    " return g ? String(g.getParameter(i ? i.UNMASKED_RENDERER_WEBGL : g.RENDERER)) : 'no WebGL'; }")
                print(f"Chromium {browser.version}, compositing {'GPU (SwiftShader GL)' if args.gpu_compositing else 'software'}"
                      f", 3D view's WebGL: {renderer}")
                view = next(f for f in page.frames if "/viewer/" in f.url)
                view.evaluate(COUNT_FRAMES)
                time.sleep(1.0)
                idle_fps, idle_view = fps(page, view)
                page.get_by_role("button", name="Play").click()
                play_fps, play_view = fps(page, view)
                page.get_by_role("button", name="Pause").click()
                print(f"dashboard loaded (plots drawn) in {load_s:.2f} s; frame rate with the 3D view open "
                      f"(target ≥ 30): the page idle {idle_fps:.0f} fps, playing {play_fps:.0f} fps; the 3D view "
                      f"idle {idle_view:.0f} fps, playing {play_view:.0f} fps")
                rows = []
                for filt in filters:
                    slider = page.get_by_test_id(f"slider-{filt}-{gains[filt]}")
                    slider.focus()
                    first, first_task, _, _ = one_move(page, filt)
                    lat, tasks, others, nets = [], [], set(), []
                    for i in range(args.moves):
                        ms, task, oth, net = one_move(page, filt, "ArrowRight" if i % 2 else "ArrowLeft")
                        lat.append(ms)
                        tasks.append(task)
                        nets.append(net)
                        others |= set(oth)
                    d = drag(page, filt, gains[filt])
                    rows.append((filt, gains[filt], first, lat, max(tasks + [first_task]), sorted(others), d,
                                 statistics.median(nets)))
                browser.close()
        finally:
            proc.terminate()
            proc.wait(timeout=20)
    print(f"\n{'filter':9} {'gain':9} {'first':>7} {'median':>7} {'p95':>7} {'max':>7} {'target':>7} "
          f"{'longest task':>12} {'drag→shown':>10} {'request':>8}  other plots redrawn")
    for filt, gain, first, lat, task, others, d, net in rows:
        p95 = pct(lat, 0.95)
        ok = "met" if p95 <= TARGET_MS.get(filt, 250) else "NOT met"
        print(f"{filt:9} {gain:9} {first:7.0f} {statistics.median(lat):7.0f} {p95:7.0f} {max(lat):7.0f} "
              f"{TARGET_MS.get(filt, 250):5.0f} {ok:7} {task:9.0f} ms {d:8.0f} ms {net:8.0f}  {', '.join(others) or '-'}")
    for filt, _, _, lat, *_ in rows:
        print(f"{filt} moves (ms, in order): {' '.join(f'{x:.0f}' for x in lat)}")
    print("(ms; first = the first move after the service started; request = the retune call's median round trip "
          "in the page (resource timing); drag target ≤ 300 ms, longest task ≤ 50 ms)")
    print(f"machine load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if errors:
        print(f"page errors: {errors}")


if __name__ == "__main__":
    main()
