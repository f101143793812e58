/**
 * Labelled form fields for the planning and admin pages, each able to show the API's message for
 * it inline. The patient form has its own richer controls (src/patients/); these are the plain
 * ones: a text/number/select/file input, its label, an optional unit and hint, and an error slot.
 */
import { ApiProblem, describeError } from "./api/errors";
import { type Child, h, uniqueId } from "./dom";
import { errorNotice } from "./ui";

export type InputLike = HTMLInputElement | HTMLSelectElement | HTMLTextAreaElement;

export interface Field<T extends InputLike = InputLike> {
  element: HTMLElement;
  input: T;
  showError(message: string | null): void;
}

export interface FieldOptions {
  unit?: string;
  hint?: string;
  /** Extra class on the wrapper (e.g. "field-flag" for a checkbox row). */
  className?: string;
}

/** Wrap `input` with its label, unit, hint and an (initially hidden) error message. */
export function field<T extends InputLike>(label: Child, input: T, options: FieldOptions = {}): Field<T> {
  if (!input.id) input.id = uniqueId("input");
  const hintId = `${input.id}-hint`;
  const errorId = `${input.id}-error`;
  const hint = options.hint ? h("p", { id: hintId, class: "field-hint" }, options.hint) : null;
  const error = h("p", { id: errorId, class: "field-error", hidden: true });
  if (hint) input.setAttribute("aria-describedby", hintId);
  const isCheckbox = input instanceof HTMLInputElement && input.type === "checkbox";
  const control = options.unit
    ? h(
        "span",
        { class: "with-unit" },
        input,
        h("span", { class: "unit", "aria-hidden": "true" }, options.unit),
      )
    : input;
  const element = isCheckbox
    ? h(
        "div",
        { class: `field field-flag ${options.className ?? ""}`.trim() },
        h("span", { class: "checkbox-row" }, input, h("label", { for: input.id }, label)),
        hint,
        error,
      )
    : h(
        "div",
        { class: `field ${options.className ?? ""}`.trim() },
        h("label", { for: input.id }, label),
        control,
        hint,
        error,
      );

  function showError(message: string | null): void {
    error.hidden = message === null;
    error.replaceChildren();
    if (message === null) {
      element.classList.remove("has-error");
      input.removeAttribute("aria-invalid");
      if (hint) input.setAttribute("aria-describedby", hintId);
      else input.removeAttribute("aria-describedby");
      return;
    }
    error.append(h("span", { "aria-hidden": "true" }, "⚠ "), message);
    element.classList.add("has-error");
    input.setAttribute("aria-invalid", "true");
    input.setAttribute("aria-describedby", hint ? `${errorId} ${hintId}` : errorId);
  }

  return { element, input, showError };
}

export function numberInput(attributes: {
  value?: number | null;
  min?: number;
  max?: number;
  step?: number | "any";
}): HTMLInputElement {
  return h("input", {
    type: "number",
    inputmode: "decimal",
    value: attributes.value ?? null,
    min: attributes.min,
    max: attributes.max,
    step: attributes.step ?? "any",
  });
}

/** A number box's value for the API: undefined when empty (leave it out), NaN when unreadable. */
export function readNumber(input: HTMLInputElement): number | undefined {
  if (input.validity.badInput) return Number.NaN;
  if (input.value.trim() === "") return undefined;
  return Number(input.value);
}

/**
 * Show an API refusal at the fields it names. `fields` maps the API's field path ("name",
 * "activities.1.frames_upload_id") to a field; returns the messages no field claimed, so the
 * caller can show them in the form's summary.
 */
export function showFieldErrors(problem: ApiProblem, fields: ReadonlyMap<string, Field>): string[] {
  for (const f of fields.values()) f.showError(null);
  const unclaimed: string[] = [];
  let first: Field | null = null;
  for (const [path, message] of problem.fieldErrors) {
    const target = fields.get(path);
    if (target) {
      target.showError(message);
      first ??= target;
    } else {
      unclaimed.push(message);
    }
  }
  first?.input.focus();
  return unclaimed;
}

export function clearFieldErrors(fields: Iterable<Field>): void {
  for (const f of fields) f.showError(null);
}

/**
 * The notice for a failed submission. Errors the API tied to a field are shown at that field and
 * the notice says `failed` and `fix`; anything else is described in words after `failed`.
 */
export function failureNotice(
  error: unknown,
  fields: ReadonlyMap<string, Field>,
  failed: string,
  fix = "",
): HTMLElement {
  const unclaimed = error instanceof ApiProblem ? showFieldErrors(error, fields) : [];
  return errorNotice(
    error instanceof ApiProblem && error.fieldErrors.size > 0
      ? [failed, fix, ...unclaimed].filter(Boolean).join(" ")
      : `${failed} ${describeError(error)}`,
  );
}
