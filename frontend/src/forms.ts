/**
 * Labelled form fields for the planning and admin pages, each able to show the API's message for
 * it inline. The patient form has its own richer controls (src/patients/); these are the plain
 * ones: a text/number/select/file input, its label, an optional unit and hint, and an error slot.
 */
import { ApiProblem, FIELDS_NEED_CORRECTING, FIELD_REQUIRED, describeError } from "./api/errors";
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

/** A box holding a number: its text and whether the browser could read it (`validity.badInput`). */
export type NumberBox = Pick<HTMLInputElement, "value" | "validity">;

/** What a form says at a number box the browser cannot read as one (the API: "Input should be a valid number"). */
export const NOT_A_NUMBER = "Enter a number.";

/**
 * Reads a form's boxes into a typed request body. What cannot be sent (text in a number box, an
 * empty box the API requires) is noted under its body path in the API's own words, and `check()`
 * throws the notes as a 422-shaped ApiProblem before any request is made, so each form shows them
 * where and as it shows the API's field errors. Ranges are left to the API. A value noted as
 * unreadable reads as NaN or "": it fills the body's type and is never sent, as `check()` throws.
 */
export class FormReader {
  private constructor(
    private readonly notes: Map<string, string>,
    private readonly prefix: string,
  ) {}

  static start(): FormReader {
    return new FormReader(new Map(), "");
  }

  /** A reader for the part of the body under `path` ("activities.0"), sharing these notes. */
  within(path: string): FormReader {
    return new FormReader(this.notes, this.path(path));
  }

  /** Note a problem of the form's own at `path` (the first note for a path is kept). */
  note(path: string, message: string): void {
    const full = this.path(path);
    if (!this.notes.has(full)) this.notes.set(full, message);
  }

  /** The number in a box the API requires. */
  number(path: string, input: NumberBox): number {
    const value = this.optionalNumber(path, input);
    if (value === undefined) this.note(path, FIELD_REQUIRED);
    return value ?? Number.NaN;
  }

  /** The number in a box, or undefined when it is empty (the field is left out of the body). */
  optionalNumber(path: string, input: NumberBox): number | undefined {
    if (input.validity.badInput || (input.value.trim() !== "" && !Number.isFinite(Number(input.value)))) {
      this.note(path, NOT_A_NUMBER);
      return Number.NaN;
    }
    return input.value.trim() === "" ? undefined : Number(input.value);
  }

  /** Text the API requires (trimmed). */
  text(path: string, value: string): string {
    if (value.trim() === "") this.note(path, FIELD_REQUIRED);
    return value.trim();
  }

  /** A choice the API requires, as one of `allowed` (its type), from a select box's value. */
  choice<T extends string | number>(path: string, value: string, allowed: readonly T[]): T {
    const chosen = allowed.find((option) => String(option) === value);
    if (chosen === undefined) this.note(path, FIELD_REQUIRED);
    return chosen ?? allowed[0];
  }

  /** Throw the notes, if any, as the API would have refused them. */
  check(): void {
    if (this.notes.size > 0) throw new ApiProblem(422, FIELDS_NEED_CORRECTING, new Map(this.notes));
  }

  private path(path: string): string {
    return [this.prefix, path].filter(Boolean).join(".");
  }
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
