// The service's error messages as the dashboard shows them: sentences, without the field tags and
// Python-style lists the API's bodies carry for programs.

/** A service message as a sentence: capitalised (unless it starts with a name such as a file's),
 *  ending in a full stop, Python-style lists (`['a', 'b']`) written out. */
export function sentence(text: string): string {
  let t = text.trim().replace(/\[((?:'[^']*'(?:, )?)+)\]/g, (_m, items: string) =>
    items.split(/, (?=')/).map((x) => x.replace(/^'|'$/g, "")).join(", "));
  if (!t) return t;
  if (/^[a-z]+(\s|,|$)/.test(t)) t = t[0].toUpperCase() + t.slice(1);
  return /[.!?]$/.test(t) ? t : t + ".";
}

/** The message of an API error body (`{code, message, field}`) as a sentence, or a fallback. */
export function errorText(err: unknown, fallback = "request failed"): string {
  if (err && typeof err === "object" && "message" in err) return sentence((err as { message: string }).message);
  return sentence(fallback);
}
