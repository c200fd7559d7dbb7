// The live-slider path: at most one request in flight per filter, the newest value next.
//
// A value pushed while nothing is in flight is sent at once (no debounce: a single move costs one
// round trip).  Values pushed while a request runs replace each other; when the request returns,
// its result is shown (it is newer than what is on screen) and the newest waiting value is sent.
// So a drag shows intermediate results as fast as the service answers and its last value one
// round trip after the previous answer — never a queue of stale requests.

export interface Coalesced<T> {
  /** Ask for `value`: sent now if idle, else after the request in flight (replacing any waiting value). */
  push(value: T): void;
  /** Abort the request in flight and forget the waiting value; nothing more is reported. */
  cancel(): void;
  /** A request is in flight or a value waits. */
  readonly busy: boolean;
}

export function coalesce<T, R>(
  run: (value: T, signal: AbortSignal) => Promise<R>,
  onResult: (result: R, value: T, more: boolean) => void,
  onError: (err: unknown, value: T, more: boolean) => void = () => {},
): Coalesced<T> {
  let inFlight: AbortController | null = null;
  let waiting: { value: T } | null = null;
  let generation = 0; // cancel() bumps it: replies of an older generation are dropped

  const send = (value: T) => {
    const gen = generation;
    const ctrl = new AbortController();
    inFlight = ctrl;
    const done = (report: (more: boolean) => void) => {
      if (gen !== generation) return;
      inFlight = null;
      const next = waiting;
      waiting = null;
      report(next !== null);
      if (next) send(next.value);
    };
    run(value, ctrl.signal).then(
      (r) => done((more) => onResult(r, value, more)),
      (e) => done((more) => onError(e, value, more)),
    );
  };

  return {
    push(value: T) {
      if (inFlight) waiting = { value };
      else send(value);
    },
    cancel() {
      generation++;
      inFlight?.abort();
      inFlight = null;
      waiting = null;
    },
    get busy() {
      return inFlight !== null || waiting !== null;
    },
  };
}
