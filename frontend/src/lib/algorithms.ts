// Colours and labels shared with the backend's plots, 3D view and reports.
import shared from "../../../shared/algorithms.json";

export type Algorithm = "ekf" | "gncf" | "madgwick" | "vqf";
export const ALGORITHMS = shared.order as Algorithm[];
export const COLORS: Record<string, string> = shared.colors;
export const LABELS: Record<string, string> = shared.labels;
/** Comparators beyond the paper (labelled so everywhere). */
export const BEYOND_PAPER = new Set<string>(shared.beyond_paper);
