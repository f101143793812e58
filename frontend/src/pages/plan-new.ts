/**
 * The new-plan wizard: patient → implant → activities and conditions → thresholds (each step in
 * `plans/wizard-steps.ts`), then POST /api/v1/plans. All four steps live in one form (only the
 * current one shown), so the API's 422 messages can be put next to any control and the wizard
 * jumps to the step holding the first.
 */
import { api, unwrap } from "../api/client";
import { ApiProblem, describeError } from "../api/errors";
import type { ConditionPublic, HipImplantPublic, PatientPublic, PlanCreate } from "../api/types";
import { h, replaceChildren } from "../dom";
import { type Field, FormReader, clearFieldErrors, showFieldErrors } from "../forms";
import {
  type WizardStep,
  activitiesStep,
  implantStep,
  patientStep,
  thresholdsStep,
} from "../plans/wizard-steps";
import { type Page, type RouteContext, navigate } from "../router";
import { setFlash } from "../flash";
import { errorNotice, pageHeading } from "../ui";

/** Discriminator tags pydantic puts into a 422 `loc` after the activity's index. */
const ACTIVITY_TAGS = new Set(["predicted", "uploaded", "recorded"]);

/**
 * A 422 field path as the wizard keys it: "activities.1.uploaded.frames_upload_id" →
 * "activities.1.frames_upload_id" (the tagged-union member is not a control of its own).
 */
export function wizardFieldPath(path: string): string {
  const parts = path.split(".");
  return parts
    .filter((part, i) => !(i === 2 && parts[0] === "activities" && ACTIVITY_TAGS.has(part)))
    .join(".");
}

/** The conditions library and which profile flag implies each (GET /jobs/kinds: one source). */
async function conditionsLibrary(signal: AbortSignal): Promise<ConditionPublic[]> {
  const kinds = await unwrap(api.GET("/api/v1/jobs/kinds", { signal }));
  const conditions = kinds.find((k) => k.name === "predictive_simulation")?.conditions ?? [];
  return conditions.filter((c) => c.name !== "healthy");
}

export async function newPlanPage(context: RouteContext): Promise<Page> {
  const [patients, implants, conditions] = await Promise.all([
    unwrap(api.GET("/api/v1/patients", { params: { query: { limit: 200 } }, signal: context.signal })),
    unwrap(api.GET("/api/v1/implants/hip", { params: { query: { limit: 200 } }, signal: context.signal })),
    conditionsLibrary(context.signal),
  ]);
  const wanted = context.query.get("patient");
  return {
    title: "New plan",
    content: wizard(patients.data, implants.data, conditions, wanted, context.signal),
  };
}

function wizard(
  patients: PatientPublic[],
  implants: HipImplantPublic[],
  conditions: ConditionPublic[],
  wantedPatient: string | null,
  signal: AbortSignal,
): HTMLElement {
  const feedback = h("div", { class: "form-feedback", tabindex: "-1" });
  const patientPart = patientStep(patients, wantedPatient);
  const implantPart = implantStep(implants);
  const activitiesPart = activitiesStep({
    selectedPatient: patientPart.selected,
    conditions,
    needPatient: () => {
      goTo(0);
      patientPart.patient.showError(
        "Choose the patient first: the predicted motions use the patient's profile.",
      );
    },
  });
  const thresholdsPart = thresholdsStep();
  patientPart.patient.input.addEventListener("change", activitiesPart.restart);
  const parts: WizardStep[] = [patientPart, implantPart, activitiesPart, thresholdsPart];

  const steps = parts.map((part, index) =>
    h(
      "fieldset",
      { class: "wizard-step", "data-step": index, hidden: index !== 0 },
      h("legend", {}, `Step ${index + 1} of ${parts.length}: ${part.title}`),
      part.content,
    ),
  );

  let current = 0;
  const stepNav = h("ol", { class: "wizard-steps", "aria-label": "Steps" });
  const back = h(
    "button",
    { type: "button", class: "button secondary", onclick: () => goTo(current - 1, true) },
    "← Back",
  );
  const next = h(
    "button",
    { type: "button", class: "button primary", onclick: () => goTo(current + 1, true) },
    "Next →",
  );
  const submit = h("button", { type: "submit", class: "button primary" }, "Start planning");

  /** Show one step; `focusFirst` moves the keyboard focus into it (after Next, Back or a step link). */
  function goTo(step: number, focusFirst = false): void {
    current = Math.max(0, Math.min(steps.length - 1, step));
    steps.forEach((s, i) => (s.hidden = i !== current));
    replaceChildren(
      stepNav,
      parts.map(({ title }, i) =>
        h(
          "li",
          { "aria-current": i === current ? "step" : null },
          h(
            "button",
            { type: "button", class: "step-link", onclick: () => goTo(i, true) },
            `${i + 1}. ${title}`,
          ),
        ),
      ),
    );
    back.hidden = current === 0;
    next.hidden = current === steps.length - 1;
    submit.hidden = current !== steps.length - 1;
    if (focusFirst)
      steps[current].querySelector<HTMLElement>("input:not([type=hidden]), select, button")?.focus();
  }
  goTo(0);

  function allFields(): Map<string, Field> {
    return new Map(parts.flatMap((part) => [...part.fields()]));
  }

  function stepOf(element: HTMLElement): number {
    const holder = element.closest<HTMLElement>(".wizard-step");
    return holder ? Number(holder.dataset.step) : current;
  }

  function showProblem(problem: ApiProblem, all: Map<string, Field>): void {
    const normalised = new Map<string, string>();
    for (const [path, message] of problem.fieldErrors) normalised.set(wizardFieldPath(path), message);
    const mapped = new ApiProblem(problem.status, problem.message, normalised);
    // Jump to the first step with a message before focusing its control.
    const first = [...normalised.keys()].map((path) => all.get(path)).find(Boolean);
    if (first) goTo(stepOf(first.element));
    const unclaimed = showFieldErrors(mapped, all);
    replaceChildren(
      feedback,
      errorNotice(
        normalised.size > 0
          ? ["The plan was not started. Correct the fields marked ⚠.", ...unclaimed].join(" ")
          : `The plan was not started. ${problem.message}`,
      ),
    );
    if (!first) feedback.focus();
  }

  async function onSubmit(event: Event): Promise<void> {
    event.preventDefault();
    const all = allFields();
    clearFieldErrors(all.values());
    replaceChildren(feedback);
    submit.disabled = true;
    try {
      // Every box is read before anything is sent: an unreadable one stops the plan with no upload.
      const reader = FormReader.start();
      const patientBody = patientPart.body(reader);
      const pending = activitiesPart.cards.map((card, index) =>
        card.read(reader.within(`activities.${index}`)),
      );
      const thresholdsBody = thresholdsPart.body(reader);
      reader.check();
      const activities = [];
      for (const [index, finish] of pending.entries()) {
        try {
          activities.push(await finish());
        } catch (error) {
          if (error instanceof ApiProblem) {
            const prefixed = new Map([...error.fieldErrors].map(([k, v]) => [`activities.${index}.${k}`, v]));
            throw new ApiProblem(error.status, error.message, prefixed);
          }
          throw error;
        }
      }
      const body: PlanCreate = { ...patientBody, ...implantPart.body(), activities, ...thresholdsBody };
      const plan = await unwrap(api.POST("/api/v1/plans", { body, signal }));
      setFlash("Planning started. The calculations run in the background; this page follows them.");
      navigate(`/plans/${plan.id}`);
    } catch (error) {
      if (signal.aborted) return;
      if (error instanceof ApiProblem) showProblem(error, all);
      else replaceChildren(feedback, errorNotice(`The plan was not started. ${describeError(error)}`));
    } finally {
      submit.disabled = false;
    }
  }

  return h(
    "section",
    { class: "plan-wizard-page" },
    pageHeading("New plan"),
    stepNav,
    h(
      "form",
      { class: "plan-wizard", novalidate: true, onsubmit: (e: Event) => void onSubmit(e) },
      feedback,
      steps,
      h("div", { class: "form-actions" }, back, next, submit),
    ),
  );
}
