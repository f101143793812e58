/**
 * One labelled control per patient field, each able to show a value from the API and show or
 * clear its own inline error message; the form reads the inputs into its typed body (FormReader).
 */
import { h, uniqueId } from "../dom";
import type { FieldSpec } from "./fields";

export type FieldValue = string | number | boolean | null;

export interface FieldControl {
  spec: FieldSpec;
  /** The wrapper element placed in the form. */
  element: HTMLElement;
  /** The input itself: the element to read and to focus when this field has an error. */
  input: HTMLInputElement | HTMLSelectElement | HTMLTextAreaElement;
  write(value: FieldValue | undefined): void;
  showError(message: string | null): void;
}

export function createControl(spec: FieldSpec): FieldControl {
  const inputId = uniqueId(`field-${spec.name}`);
  const hintId = `${inputId}-hint`;
  const errorId = `${inputId}-error`;
  const error = h("p", { id: errorId, class: "field-error", hidden: true });
  const hint = spec.hint ? h("p", { id: hintId, class: "field-hint" }, spec.hint) : null;
  const describedBy = hint ? hintId : null;
  const common = { id: inputId, name: spec.name, "aria-describedby": describedBy, "data-field": spec.name };
  const requiredMark = spec.required ? h("span", { class: "required", "aria-hidden": "true" }, " *") : null;

  let input: HTMLInputElement | HTMLSelectElement | HTMLTextAreaElement;
  let write: (value: FieldValue | undefined) => void;
  let element: HTMLElement;

  switch (spec.kind) {
    case "flag": {
      const box = h("input", { ...common, type: "checkbox" });
      input = box;
      write = (value) => {
        box.checked = value === true;
      };
      element = h(
        "div",
        { class: "field field-flag" },
        h("span", { class: "checkbox-row" }, box, h("label", { for: inputId }, spec.label)),
        hint,
        error,
      );
      break;
    }
    case "choice": {
      const select = h(
        "select",
        { ...common, "aria-required": spec.required ? "true" : null },
        h("option", { value: "" }, "Choose…"),
        spec.options.map((option) => h("option", { value: option.value }, option.label)),
      );
      input = select;
      write = (value) => {
        select.value = typeof value === "string" ? value : "";
      };
      element = labelled(spec.label, requiredMark, inputId, select, hint, error);
      break;
    }
    case "number": {
      const numberInput = h("input", {
        ...common,
        type: "number",
        inputmode: spec.integer ? "numeric" : "decimal",
        step: spec.step,
        min: spec.min,
        max: spec.max,
        "aria-required": spec.required ? "true" : null,
      });
      input = numberInput;
      write = (value) => {
        numberInput.value = typeof value === "number" ? String(value) : "";
      };
      const withUnit = spec.unit
        ? h(
            "span",
            { class: "with-unit" },
            numberInput,
            h("span", { class: "unit", "aria-hidden": "true" }, spec.unit),
          )
        : numberInput;
      element = labelled(spec.label, requiredMark, inputId, withUnit, hint, error);
      break;
    }
    case "text":
    case "textarea": {
      const text =
        spec.kind === "textarea"
          ? h("textarea", { ...common, rows: 4 })
          : h("input", {
              ...common,
              type: "text",
              autocomplete: "off",
              maxlength: spec.maxLength,
              "aria-required": spec.required ? "true" : null,
            });
      input = text;
      write = (value) => {
        text.value = typeof value === "string" ? value : "";
      };
      element = labelled(spec.label, requiredMark, inputId, text, hint, error);
      break;
    }
  }

  function showError(message: string | null): void {
    error.hidden = message === null;
    error.replaceChildren();
    if (message !== null) {
      error.append(h("span", { "aria-hidden": "true" }, "⚠ "), message);
      element.classList.add("has-error");
      input.setAttribute("aria-invalid", "true");
      input.setAttribute("aria-describedby", [errorId, describedBy].filter(Boolean).join(" "));
    } else {
      element.classList.remove("has-error");
      input.removeAttribute("aria-invalid");
      if (describedBy) input.setAttribute("aria-describedby", describedBy);
      else input.removeAttribute("aria-describedby");
    }
  }

  return { spec, element, input, write, showError };
}

function labelled(
  label: string,
  requiredMark: Node | null,
  inputId: string,
  control: Node,
  hint: Node | null,
  error: Node,
): HTMLElement {
  return h(
    "div",
    { class: "field" },
    h("label", { for: inputId }, label, requiredMark),
    control,
    hint,
    error,
  );
}
