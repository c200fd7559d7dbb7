import { afterEach, beforeEach, describe, expect, it, vi } from "vitest";
import { settle } from "./poll";

describe("settle: follow a job until it ends", () => {
  beforeEach(() => vi.useFakeTimers());
  afterEach(() => vi.useRealTimers());

  it("reads every interval, reports each state and returns the final one", async () => {
    const states = [{ status: "running", n: 1 }, { status: "running", n: 2 }, { status: "done", n: 3 }];
    const seen: number[] = [];
    const p = settle({ status: "queued", n: 0 }, async () => states.shift(), (j) => seen.push(j.n), 500);
    await vi.advanceTimersByTimeAsync(499);
    expect(seen).toEqual([]);
    await vi.advanceTimersByTimeAsync(1001);
    expect(seen).toEqual([1, 2, 3]);
    expect(await p).toEqual({ status: "done", n: 3 });
  });

  it("returns at once for a settled job and null when a read gives nothing", async () => {
    const read = vi.fn(async () => undefined);
    expect(await settle({ status: "failed" }, read, () => {}, 100)).toEqual({ status: "failed" });
    expect(read).not.toHaveBeenCalled();
    const p = settle({ status: "running" }, read, () => {}, 100);
    await vi.advanceTimersByTimeAsync(100);
    expect(await p).toBeNull();
  });
});
