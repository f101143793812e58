/**
 * Create or edit a patient profile. The form is read into the API's PatientCreate (text in a
 * number box or an empty required field is shown at the field, unsent); the API validates the
 * physiological ranges and its 422 messages are shown inline next to each field.
 */
import { api, unwrap } from "../api/client";
import { ApiProblem, describeError } from "../api/errors";
import type { PatientCreate, PatientPublic } from "../api/types";
import { h, replaceChildren } from "../dom";
import { setFlash } from "../flash";
import { FormReader } from "../forms";
import {
  PATIENT_FIELD_GROUPS,
  type PatientField,
  SEX_OPTIONS,
  SIDE_OPTIONS,
  fieldLabel,
  withUnit,
} from "../patients/fields";
import { type FieldControl, createControl } from "../patients/form-controls";
import { type Page, type RouteContext, navigate } from "../router";
import { errorNotice, pageHeading } from "../ui";

/**
 * The form's values as the API's body (the same for a new patient and for an edit); what cannot
 * be sent is noted in `reader` at its field.
 */
function patientBody(controls: ReadonlyMap<string, FieldControl>, reader: FormReader): PatientCreate {
  const input = (name: PatientField) => {
    const control = controls.get(name);
    if (!control) throw new Error(`the patient form has no ${name} field`);
    return control.input;
  };
  const ticked = (name: PatientField) => {
    const box = input(name);
    return box instanceof HTMLInputElement && box.checked;
  };
  const notes = input("notes").value; // free text keeps its line breaks; blank is sent as "" (cleared)
  return {
    external_id: reader.text("external_id", input("external_id").value),
    sex: reader.choice(
      "sex",
      input("sex").value,
      SEX_OPTIONS.map((o) => o.value),
    ),
    birth_year: reader.number("birth_year", input("birth_year")),
    height_m: reader.number("height_m", input("height_m")),
    mass_kg: reader.number("mass_kg", input("mass_kg")),
    operated_side: reader.choice(
      "operated_side",
      input("operated_side").value,
      SIDE_OPTIONS.map((o) => o.value),
    ),
    standing_pelvic_tilt_deg: reader.number("standing_pelvic_tilt_deg", input("standing_pelvic_tilt_deg")),
    sitting_pelvic_tilt_deg: reader.number("sitting_pelvic_tilt_deg", input("sitting_pelvic_tilt_deg")),
    lumbar_fusion: ticked("lumbar_fusion"),
    hip_pain: ticked("hip_pain"),
    knee_pain: ticked("knee_pain"),
    // the one field an empty box clears: "no usual chair height", sent as null
    chair_height_m: reader.optionalNumber("chair_height_m", input("chair_height_m")) ?? null,
    notes: notes.trim() === "" ? "" : notes,
  };
}

export async function newPatientPage(): Promise<Page> {
  return { title: "New patient", content: patientForm(null) };
}

export async function editPatientPage(context: RouteContext): Promise<Page> {
  const patientId = context.params[0];
  try {
    const patient = await unwrap(
      api.GET("/api/v1/patients/{patient_id}", {
        params: { path: { patient_id: patientId } },
        signal: context.signal,
      }),
    );
    return { title: `Patient ${patient.external_id}`, content: patientForm(patient) };
  } catch (error) {
    if (context.signal.aborted) throw error;
    return {
      title: "Patient not available",
      content: h(
        "section",
        {},
        pageHeading("Patient not available"),
        errorNotice(
          describeError(error),
          h("p", {}, h("a", { href: "/patients" }, "Back to the patient list")),
        ),
      ),
    };
  }
}

function patientForm(patient: PatientPublic | null): HTMLElement {
  const controls = new Map<string, FieldControl>();
  const summary = h("div", { class: "form-feedback", tabindex: "-1" });
  const saveButton = h(
    "button",
    { type: "submit", class: "button primary" },
    patient ? "Save changes" : "Save patient",
  );

  const groups = PATIENT_FIELD_GROUPS.map((group) =>
    h(
      "fieldset",
      { class: "field-group" },
      h("legend", {}, group.legend),
      h(
        "div",
        { class: "field-grid" },
        group.fields.map((spec) => {
          const control = createControl(spec);
          controls.set(spec.name, control);
          if (patient) control.write(patient[spec.name]);
          else if (spec.kind === "number" && spec.newPatientValue !== undefined)
            control.write(spec.newPatientValue);
          return control.element;
        }),
      ),
    ),
  );

  function clearErrors(): void {
    for (const control of controls.values()) control.showError(null);
    replaceChildren(summary);
  }

  /** Show each message next to its field and a summary with links to them at the top. */
  function showProblem(message: string, fieldErrors: ReadonlyMap<string, string>): void {
    const links: HTMLElement[] = [];
    const orphans: string[] = [];
    for (const [field, rawMessage] of fieldErrors) {
      const fieldMessage = withUnit(field, rawMessage);
      const control = controls.get(field);
      if (control) {
        control.showError(fieldMessage);
        links.push(
          h(
            "li",
            {},
            h(
              "a",
              {
                href: `#${control.input.id}`,
                onclick: (event: Event) => {
                  event.preventDefault();
                  control.input.focus();
                },
              },
              `${fieldLabel(field)}: ${fieldMessage}`,
            ),
          ),
        );
      } else {
        orphans.push(`${fieldLabel(field)}: ${fieldMessage}`);
      }
    }
    replaceChildren(
      summary,
      errorNotice(
        message,
        links.length > 0 || orphans.length > 0
          ? h(
              "ul",
              { class: "error-list" },
              links,
              orphans.map((text) => h("li", {}, text)),
            )
          : null,
      ),
    );
    summary.focus();
  }

  async function onSubmit(event: Event): Promise<void> {
    event.preventDefault();
    clearErrors();
    saveButton.disabled = true;
    try {
      const reader = FormReader.start();
      const body = patientBody(controls, reader);
      reader.check();
      const saved = patient
        ? await unwrap(
            api.PATCH("/api/v1/patients/{patient_id}", {
              params: { path: { patient_id: patient.id } },
              body,
            }),
          )
        : await unwrap(api.POST("/api/v1/patients", { body }));
      setFlash(
        patient ? `Changes to patient ${saved.external_id} saved.` : `Patient ${saved.external_id} added.`,
      );
      navigate(`/patients/${saved.id}`);
    } catch (error) {
      if (error instanceof ApiProblem && error.status === 409 && error.fieldErrors.size === 0) {
        // The only uniqueness rule on a patient is the MRN within the organisation.
        showProblem(error.message, new Map([["external_id", error.message]]));
      } else if (error instanceof ApiProblem) {
        showProblem(error.message, error.fieldErrors);
      } else {
        showProblem(describeError(error), new Map());
      }
    } finally {
      saveButton.disabled = false;
    }
  }

  async function onDelete(): Promise<void> {
    if (!patient) return;
    if (!window.confirm(`Delete patient ${patient.external_id}? This cannot be undone.`)) return;
    try {
      await unwrap(
        api.DELETE("/api/v1/patients/{patient_id}", { params: { path: { patient_id: patient.id } } }),
      );
      setFlash(`Patient ${patient.external_id} deleted.`);
      navigate("/patients");
    } catch (error) {
      showProblem(describeError(error), new Map());
    }
  }

  const title = patient ? `Edit patient ${patient.external_id}` : "New patient";
  return h(
    "section",
    { class: "patient-form-page" },
    pageHeading(title),
    h("p", { class: "muted" }, "Fields marked * are required."),
    h(
      "form",
      { class: "patient-form", novalidate: true, "aria-label": title, onsubmit: onSubmit },
      summary,
      groups,
      h(
        "div",
        { class: "form-actions" },
        saveButton,
        h("a", { class: "button secondary", href: "/patients" }, "Cancel"),
        patient
          ? h("button", { type: "button", class: "button danger", onclick: onDelete }, "Delete patient")
          : null,
      ),
    ),
  );
}
