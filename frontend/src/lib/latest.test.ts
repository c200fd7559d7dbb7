import { afterEach, beforeEach, describe, expect, it, vi } from "vitest";
import { latest } from "./latest";

describe("latest-wins debounced requests", () => {
  beforeEach(() => vi.useFakeTimers());
  afterEach(() => vi.useRealTimers());

  it("runs only the last value after the pause", async () => {
    const runs: number[] = [];
    const results: number[] = [];
    const l = latest<number, number>(100, async (v) => (runs.push(v), v * 10), (r) => results.push(r));
    l.push(1);
    vi.advanceTimersByTime(50);
    l.push(2);
    vi.advanceTimersByTime(50);
    l.push(3);
    expect(runs).toEqual([]);
    await vi.advanceTimersByTimeAsync(100);
    expect(runs).toEqual([3]);
    expect(results).toEqual([30]);
  });

  it("aborts a request in flight when a newer value comes, and drops its result", async () => {
    const aborted: number[] = [];
    const results: number[] = [];
    const resolvers: ((x: number) => void)[] = [];
    const l = latest<number, number>(
      10,
      (v, signal) =>
        new Promise<number>((resolve) => {
          signal.addEventListener("abort", () => aborted.push(v));
          resolvers.push(() => resolve(v));
        }),
      (r) => results.push(r),
    );
    l.push(1);
    await vi.advanceTimersByTimeAsync(10); // request for 1 in flight
    l.push(2); // aborts it
    expect(aborted).toEqual([1]);
    await vi.advanceTimersByTimeAsync(10);
    resolvers[0](1); // the stale answer arrives late: ignored
    resolvers[1](2);
    await vi.runAllTimersAsync();
    expect(results).toEqual([2]);
  });
});
