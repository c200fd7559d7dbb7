// Readable names of the hand model's DoFs (shared/hand_model.json's joints: I_MCP_flex, T_IP, …)
// and the dashboard's DoF picker: grouped by finger, with a whole-finger entry per finger.

const FINGERS: Record<string, string> = { T: "Thumb", I: "Index", M: "Middle", R: "Ring", L: "Little" };
const FINGER_ORDER = ["I", "M", "R", "L", "T"];
const MOTION: Record<string, string> = { flex: "flexion", abd: "abduction" };

/** "I_MCP_flex" → "Index MCP flexion", "I_PIP" → "Index PIP flexion", "T_CMC_abd" → "Thumb CMC abduction". */
export function dofLabel(dof: string): string {
  const [f, joint, motion] = dof.split("_");
  const finger = FINGERS[f];
  if (!finger || !joint) return dof;
  return `${finger} ${joint} ${MOTION[motion ?? "flex"] ?? motion}`;
}

/** The picker's value for a whole finger. */
export const fingerValue = (f: string) => `finger:${f}`;

/** The DoFs a picker value stands for: one DoF, or a finger's (in the model's order). */
export function chosenDofs(value: string, dofs: string[]): string[] {
  if (value.startsWith("finger:")) {
    const f = value.slice("finger:".length);
    return dofs.filter((d) => d.split("_")[0] === f);
  }
  return dofs.includes(value) ? [value] : [];
}

/** Picker groups: each finger with its whole-finger entry first, then its DoFs. */
export function dofGroups(dofs: string[]): { finger: string; label: string; options: { value: string; label: string }[] }[] {
  const known = FINGER_ORDER.filter((f) => dofs.some((d) => d.split("_")[0] === f));
  const groups = known.map((f) => {
    const mine = dofs.filter((d) => d.split("_")[0] === f);
    return {
      finger: f,
      label: FINGERS[f],
      options: [{ value: fingerValue(f), label: `${FINGERS[f]}: whole finger (${mine.length} DoFs)` },
        ...mine.map((d) => ({ value: d, label: dofLabel(d) }))],
    };
  });
  const other = dofs.filter((d) => !FINGERS[d.split("_")[0]]);
  if (other.length) groups.push({ finger: "", label: "Other", options: other.map((d) => ({ value: d, label: d })) });
  return groups;
}

/** The label of a picker value. */
export function choiceLabel(value: string): string {
  return value.startsWith("finger:") ? `${FINGERS[value.slice(7)] ?? value} finger` : dofLabel(value);
}
