/**
 * The TKA plan form: patient, knee implant, the targets of load distribution (I_LD), ligament
 * balance (I_LB) and varus/valgus angle (α_VV), a weighting preset (Table 5.3's, named by what it
 * aims at) or custom weights, bounds; when the patient has measured knee forces, the choice to
 * calibrate the ligaments to them (thesis eq. 5.10); then POST /api/v1/plans with a knee part. Every
 * label is in words with its symbol explained; the API's field names stay. The plan page
 * follows the co-simulation, sensitivity and optimisation live. Refusals are shown at the field
 * the API names ("knee.bounds_mm" …).
 */
import { api, unwrap } from "../api/client";
import { ApiProblem, describeError } from "../api/errors";
import { REFERENCE } from "../api/reference";
import type { KneePlanPart, PatientPublic, PlanCreate, UploadPublic } from "../api/types";
import { h, replaceChildren } from "../dom";
import { type Field, FormReader, clearFieldErrors, field, numberInput, showFieldErrors } from "../forms";
import { setFlash } from "../flash";
import { type Page, type RouteContext, navigate } from "../router";
import { errorNotice, pageHeading } from "../ui";

type PresetNumber = NonNullable<KneePlanPart["preset"]>;
/** What each of Table 5.3's weightings aims at, in words (its weights are the API's). */
const PRESET_WORDS: Record<PresetNumber, string> = {
  1: "Even load: aim at the target load distribution only",
  2: "Balanced ligaments: aim at the target ligament balance only",
  3: "Alignment: aim at the target varus/valgus angle only",
  4: "All three: load distribution, ligament balance and varus/valgus angle",
};
/** The three weights in words, in the API's order (w_LD, w_LB, w_VV), and what each is per. */
const WEIGHT_WORDS = {
  w_LD: "load distribution",
  w_LB: "ligament balance",
  w_VV: "varus/valgus angle",
} as const;
const WEIGHT_PER: Partial<Record<keyof typeof WEIGHT_WORDS, string>> = { w_VV: "per degree²" };

function isPresetNumber(value: number): value is PresetNumber {
  return value in PRESET_WORDS;
}

/** Table 5.3's weightings (GET /api/v1/reference), the default first; a label says what one aims at,
 * its hint the weights in words. */
const PRESETS = [...REFERENCE.knee_presets]
  .sort(
    (a, b) =>
      Number(b.preset === REFERENCE.knee_default_preset) - Number(a.preset === REFERENCE.knee_default_preset),
  )
  .flatMap((p) => {
    if (!isPresetNumber(p.preset)) return [];
    const weights = (Object.keys(WEIGHT_WORDS) as (keyof typeof WEIGHT_WORDS)[])
      .filter((w) => p[w] !== 0)
      .map((w) => [WEIGHT_WORDS[w], p[w], WEIGHT_PER[w]].filter(Boolean).join(" "));
    return [{ value: p.preset, label: PRESET_WORDS[p.preset], weights: `Weights: ${weights.join(", ")}.` }];
  });
const CUSTOM_WEIGHTS = "custom";

export async function newKneePlanPage(context: RouteContext): Promise<Page> {
  const patients = await unwrap(
    api.GET("/api/v1/patients", { params: { query: { limit: 200 } }, signal: context.signal }),
  );
  return {
    title: "New knee plan",
    content: kneeForm(patients.data, context.query.get("patient"), context.signal),
  };
}

/** The form's fields, each also in `all` under the API's path for it (where a refusal is shown). */
interface KneeFields {
  all: Map<string, Field>;
  patient: Field;
  implant: Field;
  calibration: Field;
  targets: Record<"I_LD" | "I_LB" | "alpha_VV_deg", Field>;
  preset: Field;
  weights: Record<keyof typeof WEIGHT_WORDS, Field>;
  boundsMm: Field;
  boundsDeg: Field;
  iterations: Field;
}

function kneeForm(patients: PatientPublic[], wanted: string | null, signal: AbortSignal): HTMLElement {
  const all = new Map<string, Field>();
  const fields: KneeFields = {
    all,
    patient: register(all, "patient_id", patientField(patients, wanted)),
    implant: register(all, "knee.knee_implant_id", implantField()),
    calibration: register(all, "knee.calibration_upload_id", calibrationField()),
    targets: targetFields(all),
    preset: register(all, "knee.preset", presetField()),
    weights: weightFields(all),
    boundsMm: register(
      all,
      "knee.bounds_mm",
      field("Bound of each translation", numberInput({ value: 2, min: 0.1, max: 10, step: 0.1 }), {
        unit: "± mm",
      }),
    ),
    boundsDeg: register(
      all,
      "knee.bounds_deg",
      field("Bound of each rotation", numberInput({ value: 3, min: 0.1, max: 15, step: 0.1 }), {
        unit: "± °",
      }),
    ),
    iterations: register(
      all,
      "knee.max_iterations",
      field("Optimiser iterations (at most)", numberInput({ value: 15, min: 1, max: 50, step: 1 })),
    ),
  };
  wireCalibration(fields, wanted, signal);
  const custom = customWeights(fields);
  const feedback = h("div", { role: "alert" });
  const submit = h(
    "button",
    { type: "submit", class: "button primary", "data-testid": "knee-plan-submit" },
    "Start the knee plan",
  );
  const onSubmit = (e: Event) => void submitKneePlan(e, fields, feedback, submit, signal);
  return h(
    "section",
    { class: "knee-plan-page" },
    pageHeading("New knee plan (TKA)"),
    h(
      "form",
      { class: "knee-plan-form", novalidate: true, onsubmit: onSubmit },
      feedback,
      fields.patient.element,
      fields.implant.element,
      fields.calibration.element,
      h(
        "fieldset",
        {},
        h("legend", {}, "Targets (what the optimised placement aims at)"),
        Object.values(fields.targets).map((t) => t.element),
      ),
      fields.preset.element,
      custom,
      h(
        "fieldset",
        {},
        h("legend", {}, "Limits of the search (each move from the reference placement)"),
        fields.boundsMm.element,
        fields.boundsDeg.element,
        fields.iterations.element,
      ),
      h("div", { class: "form-actions" }, submit),
    ),
  );
}

/** `f`, noted in `all` under the API's `path` for it. */
function register<F extends Field>(all: Map<string, Field>, path: string, f: F): F {
  all.set(path, f);
  return f;
}

function patientField(patients: PatientPublic[], wanted: string | null): Field {
  return field(
    "Patient",
    h(
      "select",
      { name: "patient" },
      h("option", { value: "" }, "Choose a patient…"),
      patients.map((p) =>
        h(
          "option",
          { value: p.id, selected: p.id === wanted },
          `${p.external_id} · ${p.sex}, born ${p.birth_year}`,
        ),
      ),
    ),
    { hint: "Height, mass, age and conditions come from the profile." },
  );
}

function implantField(): Field {
  return field(
    "Knee implant",
    h("select", { name: "knee_implant" }, h("option", { value: "" }, "Grand Challenge DM implant (default)")),
    { hint: "Stored knee implant records carry no articular geometry yet." },
  );
}

/** The choice of measured knee forces to calibrate to, hidden until the patient has some. */
function calibrationField(): Field {
  const calibration = field(
    "Calibrate ligaments to this patient's measured knee forces",
    h("select", { name: "calibration", "data-testid": "knee-calibration" }),
    {
      hint:
        "Fits each ligament bundle's slack length (within ±10 %) to the measured medial and lateral knee " +
        "forces before the evaluation. Measured forces of another movement than the " +
        "sit-to-stand are fitted too, and the result says so.",
    },
  );
  calibration.element.hidden = true;
  return calibration;
}

/** The three targets (load distribution, ligament balance, varus/valgus angle), 0 by default. */
function targetFields(all: Map<string, Field>): KneeFields["targets"] {
  const targetField = (name: string, label: string, unit: string, hint: string, min: number, max: number) =>
    register(
      all,
      `knee.targets.${name}`,
      field(label, numberInput({ value: 0, min, max, step: 0.01 }), { unit, hint }),
    );
  return {
    I_LD: targetField(
      "I_LD",
      "Target load distribution (I_LD, 0 = equal medial/lateral)",
      "no unit",
      "The logarithm of the medial over the lateral contact force; + more load medially (0.69: twice as " +
        "much). From −1 to 1.",
      -1,
      1,
    ),
    I_LB: targetField(
      "I_LB",
      "Target ligament balance (I_LB, 0 = balanced)",
      "no unit",
      "The logarithm of the medial over the lateral ligaments' moment; + medial side tighter. From −1 to 1.",
      -1,
      1,
    ),
    alpha_VV_deg: targetField(
      "alpha_VV_deg",
      "Target varus/valgus angle (α_VV, varus +)",
      "°",
      "The angle between the femur's and the tibia's mechanical axes seen from the front; + varus, − valgus. " +
        "From −10 to 10°.",
      -10,
      10,
    ),
  };
}

/** Table 5.3's weightings (the default first) or custom weights; the hint gives the weights in words. */
function presetField(): Field {
  return field(
    "What the placement aims at",
    h(
      "select",
      { name: "preset" },
      PRESETS.map((p) => h("option", { value: p.value }, p.label)),
      h("option", { value: CUSTOM_WEIGHTS }, "Custom weights"),
    ),
    { hint: PRESETS[0]?.weights ?? "" },
  );
}

/** The three custom weights, 1 by default. */
function weightFields(all: Map<string, Field>): KneeFields["weights"] {
  const weightField = (name: keyof typeof WEIGHT_WORDS) =>
    register(
      all,
      `knee.weights.${name}`,
      field(
        `Weight of ${WEIGHT_WORDS[name]}${WEIGHT_PER[name] ? ` (${WEIGHT_PER[name]})` : ""}`,
        numberInput({ value: 1, min: 0, max: 100, step: 0.1 }),
      ),
    );
  return { w_LD: weightField("w_LD"), w_LB: weightField("w_LB"), w_VV: weightField("w_VV") };
}

/** The custom weights' fieldset, shown when the preset choice is "Custom weights" (its hint follows the choice). */
function customWeights(fields: KneeFields): HTMLFieldSetElement {
  const { preset } = fields;
  const custom = h(
    "fieldset",
    { class: "knee-weights", hidden: true },
    h("legend", {}, "Custom weights (how much each target counts; 0 ignores it)"),
    Object.values(fields.weights).map((w) => w.element),
  );
  const presetHint = preset.element.querySelector(".field-hint");
  preset.input.addEventListener("change", () => {
    custom.hidden = preset.input.value !== CUSTOM_WEIGHTS;
    if (presetHint) {
      presetHint.textContent =
        PRESETS.find((p) => String(p.value) === preset.input.value)?.weights ??
        "Set the three weights below.";
    }
  });
  return custom;
}

function describeUpload(u: UploadPublic): string {
  return `${u.filename} (${(u.activity ?? "other").replace(/-/g, " ")}, uploaded ${u.created_at.slice(0, 10)})`;
}

/** The calibration choice follows the chosen patient (and the patient in the URL, at once). */
function wireCalibration(fields: KneeFields, wanted: string | null, signal: AbortSignal): void {
  const { patient, calibration } = fields;
  patient.input.addEventListener("change", () => {
    loadMeasurements(fields, patient.input.value, signal).catch(() => {
      calibration.element.hidden = true;
    });
  });
  if (wanted) void loadMeasurements(fields, wanted, signal).catch(() => undefined);
}

/** Offer the patient's measured knee forces for calibration; the choice stays hidden when there are none. */
async function loadMeasurements(fields: KneeFields, patientId: string, signal: AbortSignal): Promise<void> {
  const { patient, calibration } = fields;
  const select = calibration.input as HTMLSelectElement;
  replaceChildren(select);
  calibration.element.hidden = true;
  if (!patientId) return;
  const found = await unwrap(
    api.GET("/api/v1/uploads", {
      params: { query: { patient_id: patientId, purpose: "knee_forces", limit: 50 } },
      signal,
    }),
  );
  if (patient.input.value !== patientId || found.data.length === 0) return;
  replaceChildren(
    select,
    h("option", { value: "" }, "No: nominal ligament slack lengths"),
    found.data.map((u) => h("option", { value: u.id }, `Yes: ${describeUpload(u)}`)),
  );
  calibration.element.hidden = false;
}

/** The plan's body from the form; throws (nothing sent) when a box cannot be read or the patient is missing. */
function readKneePlan(fields: KneeFields): PlanCreate {
  const { patient, targets, weights, preset, calibration } = fields;
  // An empty box is left out (the API's default); text in a number box stops here, unsent.
  const reader = FormReader.start();
  if (!patient.input.value) reader.note("patient_id", "Choose the patient this plan is for.");
  const inKnee = reader.within("knee");
  const inTargets = inKnee.within("targets");
  const inWeights = inKnee.within("weights");
  const knee: KneePlanPart = {
    targets: {
      I_LD: inTargets.optionalNumber("I_LD", targets.I_LD.input),
      I_LB: inTargets.optionalNumber("I_LB", targets.I_LB.input),
      alpha_VV_deg: inTargets.optionalNumber("alpha_VV_deg", targets.alpha_VV_deg.input),
    },
    bounds_mm: inKnee.optionalNumber("bounds_mm", fields.boundsMm.input),
    bounds_deg: inKnee.optionalNumber("bounds_deg", fields.boundsDeg.input),
    max_iterations: inKnee.optionalNumber("max_iterations", fields.iterations.input),
  };
  if (fields.implant.input.value) knee.knee_implant_id = fields.implant.input.value;
  if (!calibration.element.hidden && calibration.input.value) {
    knee.calibration_upload_id = calibration.input.value;
  }
  if (preset.input.value === CUSTOM_WEIGHTS) {
    knee.weights = {
      w_LD: inWeights.number("w_LD", weights.w_LD.input),
      w_LB: inWeights.number("w_LB", weights.w_LB.input),
      w_VV: inWeights.number("w_VV", weights.w_VV.input),
    };
  } else {
    knee.preset = inKnee.choice(
      "preset",
      preset.input.value,
      PRESETS.map((p) => p.value),
    );
  }
  reader.check();
  return { patient_id: patient.input.value, knee };
}

/** POST the plan and open its page; a refusal is shown at the fields it names and in `feedback`. */
async function submitKneePlan(
  event: Event,
  fields: KneeFields,
  feedback: HTMLElement,
  submit: HTMLButtonElement,
  signal: AbortSignal,
): Promise<void> {
  event.preventDefault();
  clearFieldErrors(fields.all.values());
  replaceChildren(feedback);
  submit.disabled = true;
  try {
    const body = readKneePlan(fields);
    const plan = await unwrap(api.POST("/api/v1/plans", { body, signal }));
    setFlash(
      "Knee planning started: the co-simulation, the sensitivity and the optimisation run in the background.",
    );
    navigate(`/plans/${plan.id}`);
  } catch (error) {
    if (signal.aborted) return;
    if (error instanceof ApiProblem) {
      const unclaimed = showFieldErrors(error, fields.all);
      replaceChildren(feedback, errorNotice(["The plan was not started.", ...unclaimed].join(" ")));
    } else {
      replaceChildren(feedback, errorNotice(`The plan was not started. ${describeError(error)}`));
    }
  } finally {
    submit.disabled = false;
  }
}
