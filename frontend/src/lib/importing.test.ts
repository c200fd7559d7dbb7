import { describe, expect, it } from "vitest";
import type { ImportMapping } from "../api/client";
import { editColumn, mappingJson, missing, newColumn } from "./importing";

const UNITS = { gyr: ["rad/s", "deg/s"], acc: ["m/s^2", "g", "mg", "mm/s^2"], mag: ["uT", "nT", "mT", "T", "G", "mG"] };

describe("the import page's mapping edits", () => {
  it("writes the documented JSON, without the service's nulls", () => {
    const m: ImportMapping = {
      format: "handbench-import-mapping", version: 1, time: { column: "Time (ms)", unit: "ms", rate_hz: null },
      rates: { gyr_hz: null, acc_hz: 100 }, sensor_files: { imu1: "H_IM" }, kinds: { cal: "sensor_calibration" },
      columns: [{ column: "GyroX", sensor: null, quantity: "gyr", axis: "x", unit: "deg/s", scale: null, scale_unit: null, offset: null },
        { column: "AccX", sensor: "H_IM", quantity: "acc", axis: "x", unit: "counts", scale: 0.000244140625, scale_unit: "g", offset: null }],
    };
    const doc = JSON.parse(mappingJson(m));
    expect(doc.time).toEqual({ column: "Time (ms)", unit: "ms" });
    expect(doc.rates).toEqual({ acc_hz: 100 });
    expect(doc.columns[0]).toEqual({ column: "GyroX", quantity: "gyr", axis: "x", unit: "deg/s" });
    expect(doc.columns[1]).toEqual({ column: "AccX", sensor: "H_IM", quantity: "acc", axis: "x", unit: "counts", scale: 0.000244140625, scale_unit: "g" });
  });

  it("clears a unit the new quantity does not have, keeps one it has", () => {
    const c = { column: "a", sensor: null, quantity: "acc" as const, axis: "x" as const, unit: "g" };
    expect(editColumn(c, "quantity", "mag", UNITS).unit).toBe("");
    expect(editColumn({ ...c, unit: "counts", scale: 1, scale_unit: "g" }, "quantity", "gyr", UNITS)).toMatchObject({ unit: "counts", scale_unit: null });
    expect(editColumn(c, "scale", "0.5", UNITS).scale).toBe(0.5);
    expect(editColumn(c, "scale", "abc", UNITS).scale).toBeNull();
    expect(editColumn(c, "sensor", "", UNITS).sensor).toBeNull();
  });

  it("guesses a new column's quantity and axis from its name", () => {
    expect(newColumn("Magnetometer Z")).toMatchObject({ quantity: "mag", axis: "z", unit: "" });
    expect(newColumn("acc_y")).toMatchObject({ quantity: "acc", axis: "y" });
    expect(newColumn("omega.x")).toMatchObject({ quantity: "gyr", axis: "x" });
  });

  it("lists what is missing before the import can run", () => {
    const m: ImportMapping = { time: { column: null, rate_hz: null }, columns: [
      { column: "a", quantity: "acc", axis: "x", unit: "" }, { column: "b", quantity: "gyr", axis: "x", unit: "counts", scale: null }] };
    expect(missing(m, { r1: null, r2: "static_grasps" }, "", "1.9")).toEqual([
      "a: choose a unit", "b: counts need a scale and its unit", "r1: choose the kind of recording",
      "choose the time column, or give the rows' rate", "give the subject's id", "give the hand length in metres (0.10–0.30)"]);
    expect(missing({ ...m, time: { rate_hz: 200 }, columns: [] }, {}, "S1", "0.19")).toEqual([]);
  });
});
