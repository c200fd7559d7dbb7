// The live-slider path: debounced, latest wins.  Each new value cancels the pending timer and
// aborts the request in flight, so only the newest gains are computed and shown.

export interface Latest<T> {
  /** Ask for `value`; the request starts after `delayMs` without a newer one. */
  push(value: T): void;
  /** Abort whatever is pending or in flight. */
  cancel(): void;
}

export function latest<T, R>(
  delayMs: number,
  run: (value: T, signal: AbortSignal) => Promise<R>,
  onResult: (result: R, value: T) => void,
  onError: (err: unknown, value: T) => void = () => {},
): Latest<T> {
  let timer: ReturnType<typeof setTimeout> | null = null;
  let ctrl: AbortController | null = null;
  let seq = 0;
  const cancel = () => {
    if (timer !== null) clearTimeout(timer);
    timer = null;
    ctrl?.abort();
    ctrl = null;
  };
  return {
    push(value: T) {
      cancel();
      const mine = ++seq;
      timer = setTimeout(() => {
        timer = null;
        const c = new AbortController();
        ctrl = c;
        run(value, c.signal).then(
          (r) => {
            if (mine === seq && !c.signal.aborted) onResult(r, value);
          },
          (e) => {
            if (mine === seq && !c.signal.aborted) onError(e, value);
          },
        );
      }, delayMs);
    },
    cancel,
  };
}
