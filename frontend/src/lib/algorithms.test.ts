import { describe, expect, it } from "vitest";
import type { FilterInfo } from "../api/client";
import { COLORS, LABELS, serviceFilters } from "./algorithms";

const plugin = { name: "myfilter", label: "My filter", color: "#123456", gains: [], beyond_paper: true } as unknown as FilterInfo;

describe("serviceFilters", () => {
  it("asks again after a failed answer, then once for every caller, and learns the filters", async () => {
    let calls = 0;
    const failing = () => { calls++; return Promise.resolve({}); };
    expect(await serviceFilters(failing)).toBeUndefined();
    const ok = () => { calls++; return Promise.resolve({ data: [plugin] }); };
    const [a, b] = await Promise.all([serviceFilters(ok), serviceFilters(ok)]);
    expect(a).toEqual([plugin]);
    expect(b).toBe(a);
    expect(calls).toBe(2); // the failed one and one more
    expect(COLORS.myfilter).toBe("#123456");
    expect(LABELS.myfilter).toBe("My filter");
  });
});
