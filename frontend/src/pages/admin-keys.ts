/**
 * Admin: API keys for hospital systems — create (the full key is shown once, with a copy button),
 * list (prefix, last use, revoked or not) and revoke.
 */
import { api, unwrap } from "../api/client";
import { describeError } from "../api/errors";
import type { ApiKeyCreated, ApiKeyPublic, OrganisationPublic } from "../api/types";
import { h, replaceChildren } from "../dom";
import { type Field, failureNotice, field } from "../forms";
import { loadOrganisations, organisationNames, organisationSelect } from "../organisations";
import type { Page, RouteContext } from "../router";
import { errorNotice, formatDateTime, pageHeading } from "../ui";
import { type Column, dataTable } from "../table";

/** What the page's parts share: the areas refreshed in place and the organisations' names. */
interface KeysPageState {
  signal: AbortSignal;
  organisationName: Map<string, string>;
  listArea: HTMLElement;
  feedback: HTMLElement;
  revealed: HTMLElement;
}

export async function apiKeysPage(context: RouteContext): Promise<Page> {
  const organisations = await loadOrganisations(context.signal);
  const state: KeysPageState = {
    signal: context.signal,
    organisationName: organisationNames(organisations),
    listArea: h("div", {}),
    feedback: h("div", { class: "form-feedback" }),
    revealed: h("div", { class: "key-reveal" }),
  };
  const form = newKeyForm(state, organisations);
  await refreshKeys(state);
  return {
    title: "API keys",
    content: h(
      "section",
      { class: "admin-keys-page" },
      pageHeading("API keys"),
      state.revealed,
      state.feedback,
      form,
      h("h2", {}, "Keys"),
      state.listArea,
    ),
  };
}

/** Reload the list of keys. */
async function refreshKeys(state: KeysPageState): Promise<void> {
  try {
    const keys = await unwrap(api.GET("/api/v1/api-keys", { signal: state.signal }));
    replaceChildren(
      state.listArea,
      keys.data.length > 0
        ? keyTable(state, keys.data)
        : h("p", { class: "empty-state" }, "No API keys yet."),
    );
  } catch (error) {
    if (state.signal.aborted) return;
    replaceChildren(state.listArea, errorNotice(`The API keys could not be loaded. ${describeError(error)}`));
  }
}

/** Revoke a key once confirmed, say how that went, and refresh. */
async function revokeKey(state: KeysPageState, key: ApiKeyPublic): Promise<void> {
  if (!window.confirm(`Revoke the key “${key.name}”? Systems using it will be refused from now on.`)) return;
  try {
    await unwrap(api.POST("/api/v1/api-keys/{key_id}/revoke", { params: { path: { key_id: key.id } } }));
    replaceChildren(
      state.feedback,
      h("p", { class: "notice success", role: "status" }, `✓ Key “${key.name}” revoked.`),
    );
  } catch (error) {
    replaceChildren(state.feedback, errorNotice(`The key was not revoked. ${describeError(error)}`));
  }
  await refreshKeys(state);
}

function keyTable(state: KeysPageState, keys: ApiKeyPublic[]): HTMLElement {
  return dataTable({
    label: "API keys",
    className: "keys-table",
    rows: keys,
    rowAttributes: (key) => ({ "data-key": key.name }),
    columns: [
      { label: "Name", rowHeader: true, cell: (key) => key.name },
      { label: "Key prefix", cell: (key) => h("code", {}, `${key.prefix}…`) },
      { label: "Organisation", cell: (key) => state.organisationName.get(key.organisation_id) ?? "—" },
      { label: "Created", cell: (key) => formatDateTime(key.created_at) },
      { label: "Last used", cell: (key) => formatDateTime(key.last_used_at) },
      {
        label: "Status",
        cellAttributes: (key) => ({ "data-revoked": key.revoked_at ? "true" : "false" }),
        cell: (key) => (key.revoked_at ? `■ Revoked ${formatDateTime(key.revoked_at)}` : "✓ Active"),
      },
      {
        label: "",
        hiddenLabel: "Actions",
        cell: (key) =>
          key.revoked_at
            ? null
            : h(
                "button",
                {
                  type: "button",
                  class: "button danger",
                  "aria-label": `Revoke key ${key.name}`,
                  onclick: () => void revokeKey(state, key),
                },
                "Revoke",
              ),
      },
    ] satisfies Column<ApiKeyPublic>[],
  });
}

/** Show a new key, this once, selected and with a copy button, until the admin hides it. */
function revealKey(revealed: HTMLElement, created: ApiKeyCreated): void {
  const value = h("input", {
    type: "text",
    readonly: true,
    value: created.key,
    id: "new-api-key",
    "data-testid": "new-api-key",
    class: "key-value",
  });
  const copied = h("span", { role: "status", class: "muted" });
  replaceChildren(
    revealed,
    h(
      "div",
      { class: "notice success", role: "status" },
      h("span", { class: "notice-icon", "aria-hidden": "true" }, "✓"),
      h(
        "div",
        {},
        h(
          "p",
          {},
          `Key “${created.name}” created. Copy it now: it is shown only this once and cannot be recovered.`,
        ),
        h("label", { for: "new-api-key" }, "The new API key"),
        h("div", { class: "search-row" }, value, copyKeyButton(created.key, value, copied)),
        copied,
        h(
          "button",
          { type: "button", class: "button secondary", onclick: () => replaceChildren(revealed) },
          "I have stored the key, hide it",
        ),
      ),
    ),
  );
  value.focus();
  value.select();
}

/** Copies `key` to the clipboard, or (without clipboard permission) selects it in `value`; `copied` says which. */
function copyKeyButton(key: string, value: HTMLInputElement, copied: HTMLElement): HTMLButtonElement {
  const copy = h("button", { type: "button", class: "button secondary" }, "Copy key");
  copy.addEventListener("click", async () => {
    try {
      await navigator.clipboard.writeText(key);
      copied.textContent = "✓ Copied to the clipboard.";
    } catch {
      // No clipboard permission (e.g. plain http): select it for Ctrl+C instead.
      value.select();
      copied.textContent = "Selected: press Ctrl+C (⌘C) to copy.";
    }
  });
  return copy;
}

/** The form creating a key (name, organisation); the new key is revealed and the list refreshed. */
function newKeyForm(state: KeysPageState, organisations: OrganisationPublic[]): HTMLFormElement {
  const name = field(
    "Name (which system uses it)",
    h("input", { type: "text", maxlength: 200, name: "name" }),
  );
  const organisation = field("Organisation", organisationSelect(organisations, "My organisation"));
  const fields = new Map<string, Field>([
    ["name", name],
    ["organisation_id", organisation],
  ]);
  const formFeedback = h("div", { class: "form-feedback" });
  const form = h(
    "form",
    {
      class: "panel",
      novalidate: true,
      onsubmit: async (event: Event) => {
        event.preventDefault();
        replaceChildren(formFeedback);
        try {
          const created = await unwrap(
            api.POST("/api/v1/api-keys", {
              body: { name: name.input.value.trim(), organisation_id: organisation.input.value || null },
            }),
          );
          form.reset();
          for (const f of fields.values()) f.showError(null);
          revealKey(state.revealed, created);
          await refreshKeys(state);
        } catch (error) {
          replaceChildren(formFeedback, failureNotice(error, fields, "The key was not created."));
        }
      },
    },
    h("h2", {}, "New API key"),
    formFeedback,
    h("div", { class: "field-grid" }, name.element, organisation.element),
    h(
      "div",
      { class: "form-actions" },
      h("button", { type: "submit", class: "button primary" }, "Create key"),
    ),
  );
  return form;
}
