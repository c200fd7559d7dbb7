/** A background job's state, as the service reports runs, studies and optimisations. */
export interface Job {
  status: string;
}

const pending = (j: Job) => j.status === "queued" || j.status === "running";

/** Re-read a job every `ms` until it is neither queued nor running; `onUpdate` sees each state.
 *  Returns the settled state, or null when a read gives nothing (the job is gone). */
export async function settle<T extends Job>(start: T, read: () => Promise<T | undefined>, onUpdate: (j: T) => void,
                                            ms: number): Promise<T | null> {
  let cur = start;
  while (pending(cur)) {
    await new Promise((r) => setTimeout(r, ms));
    const next = await read();
    if (!next) return null;
    cur = next;
    onUpdate(cur);
  }
  return cur;
}
