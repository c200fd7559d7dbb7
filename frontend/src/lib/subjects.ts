/** Subjects chosen more than once for a study (a study compares different subjects: the service refuses two
 * sessions of one subject), each with the sessions that share it — said while choosing, not after "Create". */
export function duplicateSubjects(
  sessions: readonly { id: string; subject: string; name?: string | null }[],
  chosen: ReadonlySet<string>,
): { subject: string; sessions: string[] }[] {
  const by = new Map<string, string[]>();
  for (const s of sessions) {
    if (!chosen.has(s.id)) continue;
    by.set(s.subject, [...(by.get(s.subject) ?? []), s.name ?? s.id]);
  }
  return [...by].filter(([, names]) => names.length > 1).map(([subject, names]) => ({ subject, sessions: names }));
}
