import { describe, expect, it } from "vitest";
import { duplicateSubjects } from "./subjects";

describe("duplicateSubjects", () => {
  const sessions = [
    { id: "a", subject: "S01", name: "sample session" },
    { id: "b", subject: "S01", name: "S01 second visit" },
    { id: "c", subject: "S02", name: null },
    { id: "d", subject: "S03" },
  ];
  it("names each subject chosen twice with its sessions", () => {
    expect(duplicateSubjects(sessions, new Set(["a", "b", "c"]))).toEqual([
      { subject: "S01", sessions: ["sample session", "S01 second visit"] },
    ]);
  });
  it("is empty when the chosen sessions are of different subjects", () => {
    expect(duplicateSubjects(sessions, new Set(["a", "c", "d"]))).toEqual([]);
    expect(duplicateSubjects(sessions, new Set())).toEqual([]);
  });
});
