/**
 * The activity editors of the new-plan wizard. Each card is one entry of the plan's `activities`:
 * a predicted motion (sit-to-stand or stoop, with library conditions pre-filled from the patient
 * profile) or an uploaded one (a frames CSV, or an OpenSim .mot with its JointReaction .sto).
 * Files are uploaded when the plan is submitted; the card then sends their upload ids.
 */
import { api, unwrap } from "../api/client";
import { ApiProblem, FIELD_REQUIRED } from "../api/errors";
import type {
  ConditionPublic,
  PatientPublic,
  PlanActivity,
  PredictedActivity,
  RecordedActivity,
  UploadedActivity,
} from "../api/types";
import { h } from "../dom";
import { type Field, type FormReader, field, numberInput } from "../forms";

export type ConditionName = NonNullable<PredictedActivity["conditions"]>[number];

/** Plain-language labels of the predictive library's conditions (names from GET /jobs/kinds; the
 * type makes a condition the API adds a compile error here until it has a label). */
const CONDITION_LABELS: Record<Exclude<ConditionName, "healthy">, string> = {
  "lumbar-fusion": "Lumbar fusion (stiff lower back)",
  "hip-pain": "Hip pain",
  "knee-pain": "Knee pain",
  "low-chair": "Low chair",
  "high-chair": "High chair",
  weakness: "Muscle weakness",
};

const conditionLabels = new Map<string, string>(Object.entries(CONDITION_LABELS));

function isConditionName(name: string): name is ConditionName {
  return name === "healthy" || conditionLabels.has(name);
}

/** Library conditions that only say the seat height, which the sit-to-stand card sets as a number. */
const SEAT_CONDITIONS = ["low-chair", "high-chair"];

/** Which conditions the patient profile implies (the API's own default for `conditions`,
 * from the mapping GET /jobs/kinds publishes). */
export function profileConditions(patient: PatientPublic, library: ConditionPublic[]): Set<string> {
  const profile = new Map<string, unknown>(Object.entries(patient));
  return new Set(
    library
      .filter((c) => c.implied_by_profile_flag && profile.get(c.implied_by_profile_flag) === true)
      .map((c) => c.name),
  );
}

export interface ActivityCard {
  element: HTMLElement;
  /** Field paths inside the activity ("name", "frames_upload_id", "" for the whole activity). */
  fields: Map<string, Field>;
  /**
   * Reads the card's boxes into `reader` (paths inside the activity), before anything is sent; the
   * function it returns uploads the card's files if needed and gives the activity for the plan body.
   */
  read(reader: FormReader): () => Promise<PlanActivity>;
  setIndex(index: number): void;
}

interface CardContext {
  patient: PatientPublic;
  conditions: ConditionPublic[];
  onRemove: (card: ActivityCard) => void;
}

function cardFrame(title: HTMLElement, body: Node[], onRemove: () => void): HTMLElement {
  return h(
    "fieldset",
    { class: "activity-card" },
    h("legend", {}, title),
    body,
    h(
      "button",
      { type: "button", class: "button secondary remove-activity", onclick: onRemove },
      "Remove activity",
    ),
  );
}

export function predictedCard(activity: "sit-to-stand" | "stoop", context: CardContext): ActivityCard {
  const fields = new Map<string, Field>();
  const title = h("span", {});
  const kinds = ["sit-to-stand", "stoop"] as const satisfies readonly PredictedActivity["activity"][];
  const kind = field(
    "Motion",
    h(
      "select",
      { "data-field": "activity" },
      h("option", { value: "sit-to-stand", selected: activity === "sit-to-stand" }, "Sit-to-stand"),
      h("option", { value: "stoop", selected: activity === "stoop" }, "Stooping (picking something up)"),
    ),
  );
  const name = field(
    "Name in the report",
    h("input", { type: "text", maxlength: 80, value: activity, "data-field": "name" }),
    {
      hint: "Must be unique in the plan.",
    },
  );
  const implied = profileConditions(context.patient, context.conditions);
  // The seat is set by its numeric height below: no "low/high chair" tick boxes beside it.
  const shown = context.conditions.filter((c) => !SEAT_CONDITIONS.includes(c.name));
  const boxes = shown.map(({ name: condition }) => {
    const box = field(
      conditionLabels.get(condition) ?? condition,
      h("input", {
        type: "checkbox",
        value: condition,
        checked: implied.has(condition),
        "data-condition": condition,
      }),
    );
    return box;
  });
  const conditions = h(
    "fieldset",
    { class: "conditions", "data-field": "conditions" },
    h("legend", {}, "Conditions (pre-filled from the patient profile; none = healthy)"),
    h(
      "div",
      { class: "condition-grid" },
      boxes.map((b) => b.element),
    ),
  );
  const chair = field(
    "Chair height",
    numberInput({ value: context.patient.chair_height_m ?? null, min: 0.3, max: 0.7, step: 0.01 }),
    {
      unit: "m",
      hint: "0.30–0.70 m; empty: the patient's chair height.",
    },
  );
  chair.input.setAttribute("data-field", "chair_height_m");
  const strength = field("Strength scale", numberInput({ min: 0.2, max: 1.5, step: 0.05 }), {
    hint: "0.2–1.5 × normal muscle strength; empty: normal (or the weakness condition).",
  });
  strength.input.setAttribute("data-field", "strength_scale");
  fields.set("", kind);
  fields.set("activity", kind);
  fields.set("name", name);
  fields.set("conditions", boxes[0] ?? kind);
  fields.set("chair_height_m", chair);
  fields.set("strength_scale", strength);

  const syncTitle = (): void => {
    title.textContent = `Predicted ${kind.input.value === "stoop" ? "stooping" : "sit-to-stand"}`;
    chair.element.hidden = kind.input.value !== "sit-to-stand"; // a stoop has no chair
  };
  kind.input.addEventListener("change", () => {
    // Keep the default name following the motion unless the surgeon typed their own.
    if (["sit-to-stand", "stoop"].includes(name.input.value)) name.input.value = kind.input.value;
    syncTitle();
  });
  syncTitle();

  const card: ActivityCard = {
    element: cardFrame(
      title,
      [
        h("div", { class: "field-grid" }, kind.element, name.element, chair.element, strength.element),
        conditions,
      ],
      () => context.onRemove(card),
    ),
    fields,
    read(reader) {
      const activity = reader.choice("activity", kind.input.value, kinds);
      const checked = boxes.filter((b) => b.input.checked).map((b) => b.input.value);
      if (!checked.every(isConditionName))
        reader.note("conditions", "A condition is not known to this page: reload it and tick them again.");
      const body: PredictedActivity = {
        type: "predicted",
        activity,
        name: name.input.value.trim() || null,
        conditions: checked.filter(isConditionName),
        // a stoop has no chair: its (hidden) box is not read
        chair_height_m:
          activity === "sit-to-stand" ? reader.optionalNumber("chair_height_m", chair.input) : undefined,
        strength_scale: reader.optionalNumber("strength_scale", strength.input),
      };
      return async () => body;
    },
    setIndex(index) {
      card.element.dataset.activityIndex = String(index);
    },
  };
  return card;
}

/** A file chosen in the wizard, uploaded once (re-submitting after a fix does not upload again). */
function fileSlot(
  label: string,
  accept: string,
  hint: string,
  dataField: string,
): { field: Field<HTMLInputElement>; upload(): Promise<string | null> } {
  const input = h("input", { type: "file", accept, "data-field": dataField });
  const slot = field(label, input, { hint });
  let uploaded: { file: File; id: string } | null = null;
  return {
    field: slot,
    async upload() {
      const file = input.files?.[0];
      if (!file) return null;
      if (uploaded?.file === file) return uploaded.id;
      const form = new FormData();
      form.append("file", file);
      try {
        const result = await unwrap(
          api.POST("/api/v1/uploads", {
            body: form as never,
            bodySerializer: (body: unknown) => body as FormData,
          }),
        );
        uploaded = { file, id: result.id };
        return result.id;
      } catch (error) {
        // Say which file was refused, at its own control.
        const message = error instanceof ApiProblem ? error.message : "The file could not be uploaded.";
        throw new ApiProblem(
          error instanceof ApiProblem ? error.status : 0,
          `${file.name}: ${message}`,
          new Map([[dataField, message]]),
        );
      }
    },
  };
}

export function uploadedCard(source: "frames" | "opensim", context: CardContext): ActivityCard {
  const fields = new Map<string, Field>();
  const name = field(
    "Activity name",
    h("input", { type: "text", maxlength: 80, value: "", "data-field": "name" }),
    {
      hint: "e.g. stair climbing; must be unique in the plan.",
    },
  );
  fields.set("name", name);
  const slots: Partial<Record<"frames" | "motion" | "forces", ReturnType<typeof fileSlot>>> =
    source === "frames"
      ? {
          frames: fileSlot(
            "Frames CSV",
            ".csv",
            "Hip angles and hip contact force per frame (docs/conventions.md).",
            "frames_upload_id",
          ),
        }
      : {
          motion: fileSlot(
            "OpenSim motion (.mot/.sto)",
            ".mot,.sto",
            "Coordinates from inverse kinematics.",
            "motion_upload_id",
          ),
          forces: fileSlot(
            "Joint reaction forces (.sto)",
            ".sto",
            "JointReaction analysis output for the same motion.",
            "forces_upload_id",
          ),
        };
  for (const slot of Object.values(slots)) fields.set(slot.field.input.dataset.field as string, slot.field);
  fields.set("", Object.values(slots)[0]!.field);

  const title = source === "frames" ? "Uploaded motion (frames CSV)" : "Uploaded motion (OpenSim files)";
  const card: ActivityCard = {
    element: cardFrame(
      h("span", {}, title),
      [
        h(
          "div",
          { class: "field-grid" },
          name.element,
          Object.values(slots).map((s) => s.field.element),
        ),
      ],
      () => context.onRemove(card),
    ),
    fields,
    read() {
      // A missing file or name is the API's to explain (it says which files go together).
      return async () => {
        const body: UploadedActivity = { type: "uploaded", name: name.input.value.trim() };
        if (slots.frames) body.frames_upload_id = await slots.frames.upload();
        else {
          body.motion_upload_id = await slots.motion!.upload();
          body.forces_upload_id = await slots.forces!.upload();
        }
        return body;
      };
    },
    setIndex(index) {
      card.element.dataset.activityIndex = String(index);
    },
  };
  return card;
}

/**
 * A recorded motion (OpenSim IK .mot/.sto, BVH or C3D) whose hip forces the plan first computes
 * by inverse dynamics; measured ground reaction forces and a model file are optional.
 */
export function recordedCard(context: CardContext): ActivityCard {
  const fields = new Map<string, Field>();
  const name = field(
    "Activity name",
    h("input", { type: "text", maxlength: 80, value: "", "data-field": "name" }),
    { hint: "e.g. walking; must be unique in the plan." },
  );
  fields.set("name", name);
  const slots = {
    motion_upload_id: fileSlot(
      "Recorded motion",
      ".mot,.sto,.bvh,.c3d",
      "OpenSim inverse kinematics (.mot/.sto), BVH or C3D.",
      "motion_upload_id",
    ),
    grf_mot_upload_id: fileSlot(
      "Ground reaction forces (optional)",
      ".mot",
      "Measured external loads (.mot); without them the forces are estimated.",
      "grf_mot_upload_id",
    ),
    grf_xml_upload_id: fileSlot(
      "External loads description (optional)",
      ".xml",
      "OpenSim ExternalLoads .xml for the forces file.",
      "grf_xml_upload_id",
    ),
    model_upload_id: fileSlot(
      "OpenSim model (optional)",
      ".osim",
      "Instead of scaling the generic model to the patient.",
      "model_upload_id",
    ),
  };
  for (const [key, slot] of Object.entries(slots)) fields.set(key, slot.field);
  fields.set("", slots.motion_upload_id.field);

  const card: ActivityCard = {
    element: cardFrame(
      h("span", {}, "Recorded motion (hip forces by inverse dynamics)"),
      [
        h(
          "div",
          { class: "field-grid" },
          name.element,
          Object.values(slots).map((s) => s.field.element),
        ),
      ],
      () => context.onRemove(card),
    ),
    fields,
    read(reader) {
      if (!slots.motion_upload_id.field.input.files?.length) reader.note("motion_upload_id", FIELD_REQUIRED);
      return async () => {
        const body: RecordedActivity = {
          type: "recorded",
          name: name.input.value.trim(),
          // chosen: read() noted it otherwise, and nothing is sent then
          motion_upload_id: (await slots.motion_upload_id.upload()) ?? "",
        };
        for (const key of ["grf_mot_upload_id", "grf_xml_upload_id", "model_upload_id"] as const) {
          const id = await slots[key].upload();
          if (id !== null) body[key] = id;
        }
        return body;
      };
    },
    setIndex(index) {
      card.element.dataset.activityIndex = String(index);
    },
  };
  return card;
}
