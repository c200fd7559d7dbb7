// Colours and labels shared with the backend's plots, 3D view and reports.
import shared from "../../../shared/algorithms.json";

export type Algorithm = "ekf" | "gncf" | "madgwick";
export const ALGORITHMS = shared.order as Algorithm[];
export const COLORS: Record<string, string> = shared.colors;
export const LABELS: Record<string, string> = shared.labels;
