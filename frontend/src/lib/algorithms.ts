// Colours and labels of the filters, as the backend's filter registry defines them.
// shared/algorithms.json is generated from that registry (the built-in filters, known at build
// time); learnFilters() adds what /api/filters reports at run time (plug-in filters included).
import shared from "../../../shared/algorithms.json";
import type { FilterInfo, Schemas } from "../api/client";

/** A filter's name: the API's enum, generated from the registry. */
export type Algorithm = Schemas["FilterInfo"]["name"];
export const ALGORITHMS: Algorithm[] = [...(shared.order as Algorithm[])];
export const COLORS: Record<string, string> = { ...shared.colors };
export const LABELS: Record<string, string> = { ...shared.labels };
/** Comparators beyond the paper (labelled so everywhere). */
export const BEYOND_PAPER = new Set<string>(shared.beyond_paper);

let asked: Promise<FilterInfo[] | undefined> | null = null;
/** The service's filters, asked for once per page (the app's start and a dashboard share the
 *  answer) and learnt: a failed answer is asked again next time. */
export function serviceFilters(get: () => Promise<{ data?: FilterInfo[] }>): Promise<FilterInfo[] | undefined> {
  asked ??= get().then(({ data }) => {
    if (data) learnFilters(data);
    else asked = null;
    return data;
  }, (e: unknown) => {
    asked = null;
    throw e;
  });
  return asked;
}

/** Take the service's list of filters as the truth: order, colours, labels. */
export function learnFilters(filters: FilterInfo[]): void {
  for (const f of filters) {
    if (!ALGORITHMS.includes(f.name)) ALGORITHMS.push(f.name);
    COLORS[f.name] = f.color;
    LABELS[f.name] = f.label;
    if (f.beyond_paper) BEYOND_PAPER.add(f.name);
  }
}
