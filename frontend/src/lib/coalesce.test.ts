import { describe, expect, it } from "vitest";
import { coalesce } from "./coalesce";

/** A run whose requests resolve when the test says so. */
function controlled() {
  const calls: { value: number; resolve: (r: number) => void; reject: (e: Error) => void; signal: AbortSignal }[] = [];
  const run = (value: number, signal: AbortSignal) =>
    new Promise<number>((resolve, reject) => calls.push({ value, resolve, reject, signal }));
  return { calls, run };
}
const tick = () => new Promise((r) => setTimeout(r, 0));

describe("one request in flight, the newest value next", () => {
  it("sends a value at once when idle", () => {
    const { calls, run } = controlled();
    const c = coalesce(run, () => {});
    c.push(1);
    expect(calls.map((x) => x.value)).toEqual([1]);
    expect(c.busy).toBe(true);
  });

  it("sends only the newest of the values pushed while a request runs, after it", async () => {
    const { calls, run } = controlled();
    const shown: [number, number, boolean][] = [];
    const c = coalesce(run, (r, v, more) => shown.push([r, v, more]));
    c.push(1);
    c.push(2);
    c.push(3);
    c.push(4);
    expect(calls.map((x) => x.value)).toEqual([1]);
    calls[0].resolve(10);
    await tick();
    expect(shown).toEqual([[10, 1, true]]); // shown (newer than the screen), more to come
    expect(calls.map((x) => x.value)).toEqual([1, 4]);
    calls[1].resolve(40);
    await tick();
    expect(shown).toEqual([[10, 1, true], [40, 4, false]]);
    expect(c.busy).toBe(false);
  });

  it("reports an error and still sends the waiting value", async () => {
    const { calls, run } = controlled();
    const errors: number[] = [];
    const shown: number[] = [];
    const c = coalesce(run, (r) => shown.push(r), (_e, v) => errors.push(v));
    c.push(1);
    c.push(2);
    calls[0].reject(new Error("422"));
    await tick();
    expect(errors).toEqual([1]);
    expect(calls.map((x) => x.value)).toEqual([1, 2]);
    calls[1].resolve(20);
    await tick();
    expect(shown).toEqual([20]);
  });

  it("cancel aborts the request in flight, forgets the waiting value and drops late replies", async () => {
    const { calls, run } = controlled();
    const shown: number[] = [];
    const c = coalesce(run, (r) => shown.push(r));
    c.push(1);
    c.push(2);
    c.cancel();
    expect(calls[0].signal.aborted).toBe(true);
    calls[0].resolve(10);
    await tick();
    expect(shown).toEqual([]);
    expect(calls.length).toBe(1);
    expect(c.busy).toBe(false);
    c.push(3); // usable again
    calls[1].resolve(30);
    await tick();
    expect(shown).toEqual([30]);
  });
});
