/**
 * The knee part of a plan's results (TKA, thesis chapter 5): the recommended displacement table
 * (Table 5.3's layout), I_LD / I_LB / α_VV against knee flexion for the original and the optimised
 * placement with the targets and the low/mid/high flexion bands shaded (Fig. 5.20), the
 * sensitivity bars per component, DoF and band (Fig. 5.19), the secondary kinematics against
 * flexion and the medial/lateral contact forces against time; whether the ligaments were calibrated
 * to measured knee forces (thesis eq. 5.10), to what data, and how well; and the 3D view
 * (knee-scene.ts, loaded when opened). Every number comes from the result.
 */
import type { PlotlyStatic } from "plotly.js-dist-min";

import { REFERENCE } from "../api/reference";
import type { KneeBands, KneeFrame, PlanKneeResult } from "../api/types";
import { h } from "../dom";
import { scrollRegion } from "../table";
import { kneeScenePanel } from "./knee-scene";
import { PLOT_CONFIG, whenAttached } from "./plotly";

type IndexName = "I_LD" | "I_LB" | "alpha_VV_deg";
type BandName = "low" | "mid" | "high";

const INDICES: { name: IndexName; label: string; axis: string; target: "I_LD" | "I_LB" | "alpha_VV_deg" }[] =
  [
    { name: "I_LD", label: "Load distribution I_LD", axis: "I_LD (no unit, medial +)", target: "I_LD" },
    {
      name: "I_LB",
      label: "Ligament balance I_LB",
      axis: "I_LB (no unit, medial tighter +)",
      target: "I_LB",
    },
    {
      name: "alpha_VV_deg",
      label: "Varus/valgus angle α_VV",
      axis: "α_VV (°, varus +)",
      target: "alpha_VV_deg",
    },
  ];
const [LOW_EDGE_DEG, HIGH_EDGE_DEG] = REFERENCE.knee_flexion_band_edges_deg;
const BANDS: { name: BandName; label: string; from: number; to: number; colour: string }[] = [
  {
    name: "low",
    label: `low < ${LOW_EDGE_DEG}°`,
    from: -10,
    to: LOW_EDGE_DEG,
    colour: "rgba(33,102,172,0.08)",
  },
  {
    name: "mid",
    label: `mid ${LOW_EDGE_DEG}–${HIGH_EDGE_DEG}°`,
    from: LOW_EDGE_DEG,
    to: HIGH_EDGE_DEG,
    colour: "rgba(90,174,97,0.10)",
  },
  {
    name: "high",
    label: `high > ${HIGH_EDGE_DEG}°`,
    from: HIGH_EDGE_DEG,
    to: 130,
    colour: "rgba(230,145,56,0.10)",
  },
];
const DOF_UNITS: Record<string, string> = {
  anterior: "mm",
  superior: "mm",
  lateral: "mm",
  abduction: "°",
  internal: "°",
  flexion: "°",
};

/** The secondary coordinates in words (tibia and kneecap relative to the femur; the femur's frame:
 * x anterior, y superior, z lateral for a right knee). */
const SECONDARY_WORDS: Record<keyof KneeFrame["secondary"], string> = {
  knee_tx_mm: "Tibia, front–back (anterior +)",
  knee_ty_mm: "Tibia, up–down (superior +)",
  knee_tz_mm: "Tibia, side to side (lateral +)",
  pf_tx_mm: "Kneecap, front–back (anterior +)",
  pf_ty_mm: "Kneecap, up–down (superior +)",
  pf_tz_mm: "Kneecap, side to side (lateral +)",
  knee_add_deg: "Tibia, ab/adduction",
  knee_rot_deg: "Tibia, axial rotation",
  pf_flex_deg: "Kneecap, flexion",
  pf_rot_deg: "Kneecap, rotation",
  pf_tilt_deg: "Kneecap, tilt",
};

/** The co-simulation's status in words (the worker's progress message says the same). */
const CO_SIMULATION_WORDS: Record<string, string> = {
  converged: "settled",
  "sek-not-converged": "still moving at the pass limit",
  "frames-not-converged": "not solved at some knee positions",
  "prediction-failed": "not found: the sit-to-stand could not be predicted",
};

const fixed = (v: number | null | undefined, digits: number): string =>
  typeof v === "number" && Number.isFinite(v) ? v.toFixed(digits) : "—";

function plot(
  Plotly: PlotlyStatic,
  testId: string,
  data: Record<string, unknown>[],
  layout: Record<string, unknown>,
  signal: AbortSignal,
): HTMLElement {
  const element = h("div", { class: "plot", "data-testid": testId });
  whenAttached(
    element,
    () => void Plotly.newPlot(element, data, { margin: { t: 40, r: 20 }, ...layout }, PLOT_CONFIG),
    signal,
  );
  return element;
}

/** Table 5.3's layout: one row per component, the six DoFs as columns, in the surgeon's terms. */
export function displacementTable(knee: PlanKneeResult): HTMLElement {
  const dofs = ["anterior", "superior", "lateral", "abduction", "internal", "flexion"];
  const row = (component: "femoral" | "tibial") =>
    h(
      "tr",
      {},
      h(
        "th",
        { scope: "row", class: "wrap" },
        component === "femoral" ? "Femoral component" : "Tibial component",
      ),
      dofs.map((dof) => {
        const item = knee.recommended_displacement.find((r) => r.component === component && r.dof === dof);
        return h(
          "td",
          {
            class: "num",
            "data-testid": `displacement-${component}-${dof}`,
            title: item?.at_bound ? "at its bound" : null,
          },
          item ? `${item.value.toFixed(2)}${item.at_bound ? "*" : ""}` : "—",
        );
      }),
    );
  return h(
    "div",
    {},
    scrollRegion(
      "Recommended displacement",
      h(
        "table",
        { class: "data-table", "data-testid": "knee-displacement-table" },
        h(
          "thead",
          {},
          h(
            "tr",
            {},
            h("th", { scope: "col" }, "Component"),
            dofs.map((dof) => h("th", { scope: "col", class: "num wrap" }, `${dof} (${DOF_UNITS[dof]})`)),
          ),
        ),
        h("tbody", {}, row("femoral"), row("tibial")),
      ),
    ),
    h(
      "p",
      { class: "muted" },
      "Displacement from the reference placement; + anterior, superior, lateral; abduction raises the " +
        "component's medial side. * at its bound.",
    ),
  );
}

/** Band means before and after, per index: each band's name over its two columns. */
export function bandsTable(before: KneeBands, after: KneeBands): HTMLElement {
  return scrollRegion(
    "Flexion-band means",
    h(
      "table",
      { class: "data-table", "data-testid": "knee-bands-table" },
      h(
        "thead",
        {},
        h(
          "tr",
          {},
          h("th", { scope: "col", rowspan: 2 }, "Index"),
          BANDS.map((b) => h("th", { scope: "colgroup", colspan: 2, class: "band-head" }, b.label)),
        ),
        h(
          "tr",
          {},
          BANDS.map(() => [
            h("th", { scope: "col", class: "num" }, "before"),
            h("th", { scope: "col", class: "num" }, "after"),
          ]),
        ),
      ),
      h(
        "tbody",
        {},
        INDICES.map((index) =>
          h(
            "tr",
            {},
            h("th", { scope: "row", class: "wrap" }, index.axis),
            BANDS.map((b) => [
              h(
                "td",
                { class: "num", "data-testid": `band-${index.name}-${b.name}-before` },
                fixed(before[b.name][index.name], 3),
              ),
              h(
                "td",
                { class: "num", "data-testid": `band-${index.name}-${b.name}-after` },
                fixed(after[b.name][index.name], 3),
              ),
            ]),
          ),
        ),
      ),
    ),
  );
}

function bandShapes(): Record<string, unknown>[] {
  return BANDS.map((b) => ({
    type: "rect",
    xref: "x",
    yref: "paper",
    x0: Math.max(b.from, 0),
    x1: b.to,
    y0: 0,
    y1: 1,
    fillcolor: b.colour,
    line: { width: 0 },
    layer: "below",
  }));
}

function converged(frames: KneeFrame[]): KneeFrame[] {
  return frames.filter((f) => f.converged);
}

/** Fig. 5.20: one index against knee flexion, original vs optimised, target line, bands shaded. */
function indexPlot(
  Plotly: PlotlyStatic,
  knee: PlanKneeResult,
  index: (typeof INDICES)[number],
  signal: AbortSignal,
): HTMLElement {
  const before = converged(knee.placement.frames_before);
  const after = converged(knee.placement.frames_after);
  const target = knee.placement.targets[index.target];
  const flexion = [...before, ...after].map((f) => f.knee_flexion_deg);
  const range = [Math.min(0, ...flexion), Math.max(...flexion)];
  return plot(
    Plotly,
    `knee-index-${index.name}`,
    [
      {
        x: before.map((f) => f.knee_flexion_deg),
        y: before.map((f) => f[index.name]),
        name: "original placement",
        mode: "lines+markers",
        marker: { size: 4 },
        line: { color: "#5e3c99" },
      },
      {
        x: after.map((f) => f.knee_flexion_deg),
        y: after.map((f) => f[index.name]),
        name: "optimised placement",
        mode: "lines+markers",
        marker: { size: 4 },
        line: { color: "#e66101" },
      },
      {
        x: range,
        y: [target, target],
        name: `target ${target}`,
        mode: "lines",
        line: { dash: "dash", color: "#333" },
      },
    ],
    {
      title: { text: `${index.label} during sit-to-stand` },
      xaxis: { title: { text: "Knee flexion (°)" }, ticksuffix: "°" },
      yaxis: { title: { text: index.axis } },
      shapes: bandShapes(),
      annotations: BANDS.map((b) => ({
        x: (Math.max(b.from, 0) + Math.min(b.to, range[1])) / 2,
        y: 1,
        xref: "x",
        yref: "paper",
        text: b.label,
        showarrow: false,
        yanchor: "bottom",
      })),
    },
    signal,
  );
}

/** Fig. 5.19: the change of each index's band mean for each perturbation (±1 mm / ±3°). */
function sensitivityPlot(
  Plotly: PlotlyStatic,
  knee: PlanKneeResult,
  index: (typeof INDICES)[number],
  signal: AbortSignal,
): HTMLElement {
  const effects = knee.sensitivity.effects;
  const key = `d_${index.name}` as "d_I_LD" | "d_I_LB" | "d_alpha_VV_deg";
  const label = (e: (typeof effects)[number]) =>
    `${e.component === "femoral" ? "F" : "T"} ${e.dof} ${e.step > 0 ? "+" : ""}${e.step}` +
    (DOF_UNITS[e.dof] === "mm" ? " mm" : DOF_UNITS[e.dof]);
  return plot(
    Plotly,
    `knee-sensitivity-${index.name}`,
    BANDS.map((b) => {
      const rows = effects.filter((e) => e.band === b.name);
      return { type: "bar", name: b.label, x: rows.map(label), y: rows.map((e) => e[key]) };
    }),
    {
      title: { text: `Sensitivity of ${index.label} (band means, F femoral / T tibial)` },
      barmode: "group",
      xaxis: {
        title: { text: "Perturbation (component, DoF, step: mm or °)" },
        tickangle: -60,
        automargin: true,
      },
      yaxis: { title: { text: `Δ ${index.axis}` } },
    },
    signal,
  );
}

/** Fig. 5.10: the secondary kinematics of the evaluation at the reference placement. */
function secondaryPlots(Plotly: PlotlyStatic, knee: PlanKneeResult, signal: AbortSignal): HTMLElement[] {
  const frames = converged(knee.evaluation.frames);
  const x = frames.map((f) => f.knee_flexion_deg);
  const series = (names: (keyof KneeFrame["secondary"])[]) =>
    names.map((n) => ({ x, y: frames.map((f) => f.secondary[n]), name: SECONDARY_WORDS[n], mode: "lines" }));
  return [
    plot(
      Plotly,
      "knee-secondary-translations",
      series(["knee_tx_mm", "knee_ty_mm", "knee_tz_mm", "pf_tx_mm", "pf_ty_mm", "pf_tz_mm"]),
      {
        title: { text: "Secondary translations (tibia and patella in the femur)" },
        xaxis: { title: { text: "Knee flexion (°)" }, ticksuffix: "°" },
        yaxis: { title: { text: "Translation (mm)" } },
      },
      signal,
    ),
    plot(
      Plotly,
      "knee-secondary-rotations",
      series(["knee_add_deg", "knee_rot_deg", "pf_flex_deg", "pf_rot_deg", "pf_tilt_deg"]),
      {
        title: { text: "Secondary rotations" },
        xaxis: { title: { text: "Knee flexion (°)" }, ticksuffix: "°" },
        yaxis: { title: { text: "Rotation (°)" } },
      },
      signal,
    ),
  ];
}

function forcePlot(Plotly: PlotlyStatic, knee: PlanKneeResult, signal: AbortSignal): HTMLElement {
  const frames = converged(knee.evaluation.frames);
  const t = frames.map((f) => f.time_s);
  return plot(
    Plotly,
    "knee-contact-forces",
    [
      { x: t, y: frames.map((f) => f.medial_force_N), name: "medial", mode: "lines" },
      { x: t, y: frames.map((f) => f.lateral_force_N), name: "lateral", mode: "lines" },
    ],
    {
      title: { text: "Tibiofemoral contact force (reference placement)" },
      xaxis: { title: { text: "Time (s)" } },
      yaxis: { title: { text: "Contact force (N)" } },
    },
    signal,
  );
}

type Calibration = NonNullable<PlanKneeResult["evaluation"]["calibration"]>;

/** What the ligaments were calibrated to, the fit, and the changed slack lengths per bundle. */
function calibrationView(knee: PlanKneeResult): HTMLElement {
  const c: Calibration | null | undefined = knee.evaluation.calibration;
  if (!c) {
    const preCalibrated = REFERENCE.knee_calibrated_ligament_sets.includes(knee.evaluation.ligaments);
    return h(
      "p",
      { class: "muted", "data-testid": "knee-calibration" },
      preCalibrated
        ? "Ligaments: slack lengths calibrated on another patient's measured knee forces in walking (not on this patient's)."
        : "Ligaments: nominal slack lengths (not calibrated to this patient's measured knee forces).",
    );
  }
  const changed = c.bundles.filter((b) => Math.abs(b.slack_length_factor - 1) >= 5e-4);
  return h(
    "div",
    { class: "knee-calibration", "data-testid": "knee-calibration" },
    h("h3", {}, "Ligaments calibrated to measured knee forces"),
    h("p", {}, c.note),
    c.same_motion
      ? null
      : h(
          "p",
          { class: "notice warning", role: "note" },
          `⚠ The measured forces are from ${c.measured_activity.replace(/-/g, " ")}, not the simulated ` +
            "sit-to-stand.",
        ),
    h(
      "p",
      {},
      `Fit of the medial and lateral forces: RMS ${fixed(c.rms_before_N, 0)} N (${fixed(c.rms_before_bw, 2)} BW) ` +
        `with the nominal slack lengths, ${fixed(c.rms_after_N, 0)} N (${fixed(c.rms_after_bw, 2)} BW) ` +
        `calibrated; ${c.iterations} of at most ${c.max_iterations} optimiser iterations, ` +
        `${c.status}.`,
    ),
    changed.length === 0
      ? h("p", { class: "muted" }, "No slack length changed by 0.05 % or more.")
      : h(
          "table",
          { class: "data-table" },
          h("caption", {}, "Slack lengths changed by the calibration (× nominal, limit ±10 %)"),
          h(
            "thead",
            {},
            h("tr", {}, h("th", { scope: "col" }, "Ligament bundle"), h("th", { scope: "col" }, "× nominal")),
          ),
          h(
            "tbody",
            {},
            changed.map((b) =>
              h(
                "tr",
                {},
                h("th", { scope: "row" }, b.name),
                h(
                  "td",
                  { class: "numeric" },
                  fixed(b.slack_length_factor, 3) + (b.at_limit ? " (at limit)" : ""),
                ),
              ),
            ),
          ),
        ),
  );
}

/** The recommendation first (the API's and the PDF's ``knee.recommendation``): the summary, the
 * moves in order of effect with their expected changes, what gets worse, the moves too small to
 * set folded away, and each index defined in words. */
export function kneeRecommendationView(knee: PlanKneeResult): HTMLElement {
  const rec = knee.recommendation;
  return h(
    "div",
    { class: "knee-recommendation", "data-testid": "knee-recommendation" },
    h("p", { class: "recommendation-summary", "data-testid": "knee-recommendation-summary" }, rec.summary),
    rec.moves.length
      ? h(
          "ol",
          { "data-testid": "knee-moves" },
          rec.moves.map((move) =>
            h(
              "li",
              {},
              h("strong", {}, move.words),
              move.expected_words.length ? `: ${move.expected_words.join("; ")}.` : ".",
            ),
          ),
        )
      : null,
    rec.worse.length
      ? h(
          "p",
          { class: "notice warning", role: "note", "data-testid": "knee-worse" },
          "Gets worse: " + rec.worse.map((w) => w.words).join("; ") + ".",
        )
      : null,
    rec.folded.length
      ? h(
          "details",
          { "data-testid": "knee-folded" },
          h(
            "summary",
            {},
            `${rec.folded.length} change(s) below what can be set (${rec.settable.mm} mm / ${rec.settable.deg}°)`,
          ),
          h(
            "ul",
            {},
            rec.folded.map((move) => h("li", {}, move.words)),
          ),
        )
      : null,
    h(
      "details",
      { "data-testid": "knee-definitions" },
      h("summary", {}, "What the indices mean"),
      h(
        "ul",
        {},
        Object.values(rec.definitions).map((text) => h("li", {}, text)),
      ),
    ),
  );
}

export function kneeResultView(Plotly: PlotlyStatic, knee: PlanKneeResult, signal: AbortSignal): HTMLElement {
  const co = knee.evaluation.co_simulation;
  return h(
    "section",
    { class: "knee-results", "data-testid": "knee-results" },
    h("h2", {}, `Knee (${knee.side}): recommended component placement`),
    knee.side === "left"
      ? h(
          "p",
          { class: "muted", "data-testid": "knee-side-note" },
          "The knee model is a right knee; this left knee is its mirror image. Medial, lateral, internal and " +
            "abduction keep their anatomical meaning, so every index and displacement below holds as it is.",
        )
      : null,
    kneeRecommendationView(knee),
    knee.converged
      ? null
      : h(
          "p",
          { class: "notice warning", role: "note", "data-testid": "knee-not-converged" },
          "⚠ Not converged (knee loads " +
            (CO_SIMULATION_WORDS[co.status] ?? co.status.replace(/-/g, " ")) +
            "; optimiser " +
            (knee.placement.optimiser_status ?? knee.placement.optimiser_message) +
            "): read the figures with care.",
        ),
    h(
      "p",
      { class: "muted" },
      `Targets: load distribution I_LD ${knee.placement.targets.I_LD}, ligament balance I_LB ` +
        `${knee.placement.targets.I_LB}, varus/valgus α_VV ${knee.placement.targets.alpha_VV_deg}°. ` +
        `Weights: load distribution ${knee.placement.weights.w_LD}, ligament balance ` +
        `${knee.placement.weights.w_LB}, varus/valgus ${knee.placement.weights.w_VV} (per degree²); ` +
        `each move within ±${knee.placement.bounds_mm} mm / ±${knee.placement.bounds_deg}°. ` +
        `Distance from the targets (weighted, lower is closer): ${fixed(knee.cost_before, 2)} before, ` +
        `${fixed(knee.cost_after, 2)} after.`,
    ),
    calibrationView(knee),
    displacementTable(knee),
    h("h3", {}, "Flexion-band means before and after"),
    bandsTable(knee.bands_before, knee.bands_after),
    h("h3", {}, "Indices against knee flexion"),
    INDICES.map((index) => indexPlot(Plotly, knee, index, signal)),
    h("h3", {}, "Sensitivity (±1 mm / ±3°)"),
    h(
      "p",
      { class: "muted", "data-testid": "knee-sensitivity-note" },
      // the PDF's words and figures, from their one source (engine/knee/validation_statements.py)
      REFERENCE.knee_sensitivity_note,
    ),
    INDICES.map((index) => sensitivityPlot(Plotly, knee, index, signal)),
    h("h3", {}, "Secondary kinematics and contact forces"),
    secondaryPlots(Plotly, knee, signal),
    forcePlot(Plotly, knee, signal),
    kneeScenePanel(Plotly, knee, signal),
  );
}
