import { describe, expect, it } from "vitest";
import { errorText, sentence } from "./messages";

describe("service messages as sentences", () => {
  it("capitalises, ends with a full stop and writes lists out", () => {
    expect(sentence("unknown hand(s) ['ekf', 'x']; expected some of ['ekf', 'gncf']"))
      .toBe("Unknown hand(s) ekf, x; expected some of ekf, gncf.");
    expect(sentence("the folder has no session.json")).toBe("The folder has no session.json.");
    expect(sentence("Already a sentence.")).toBe("Already a sentence.");
  });
  it("leaves the field tag out of an error body's text", () => {
    expect(errorText({ code: "invalid_session", message: "session.json: missing manifest", field: "session.json:file" }))
      .toBe("session.json: missing manifest.");
    expect(errorText(null, "upload failed (HTTP 502)")).toBe("Upload failed (HTTP 502).");
  });
});
