/**
 * Admin: the append-only audit log — who created, viewed, changed or exported which patient or
 * plan, when, from which user or key — with filters kept in the URL and cursor pages.
 */
import { api, unwrap } from "../api/client";
import { describeError } from "../api/errors";
import type { AuditEventPublic } from "../api/types";
import { h } from "../dom";
import { field } from "../forms";
import { loadOrganisations, organisationNames, organisationSelect } from "../organisations";
import { type Page, type RouteContext, navigate } from "../router";
import { errorNotice, formatDateTime, pageHeading } from "../ui";
import { type Column, dataTable } from "../table";

const TEXT_FILTERS = [
  ["actor", "Who (email or key)"],
  ["action", "Action (e.g. create, view, export)"],
  ["entity_type", "Record type (e.g. patient, plan)"],
  ["entity_id", "Record id"],
] as const;

export async function adminAuditPage(context: RouteContext): Promise<Page> {
  const query = context.query;
  const organisations = await loadOrganisations(context.signal);
  const organisationName = organisationNames(organisations);

  const texts = TEXT_FILTERS.map(([name, label]) =>
    field(label, h("input", { type: "search", name, value: query.get(name) ?? "", autocomplete: "off" })),
  );
  const organisation = field(
    "Organisation",
    organisationSelect(organisations, "All organisations", query.get("organisation_id")),
  );
  const all = [...texts, organisation];
  const filters = h(
    "form",
    {
      class: "filter-form",
      role: "search",
      onsubmit: (event: Event) => {
        event.preventDefault();
        const params = new URLSearchParams();
        for (const f of all) if (f.input.value.trim()) params.set(f.input.name, f.input.value.trim());
        navigate(`/admin/audit${params.size ? `?${params}` : ""}`);
      },
    },
    all.map((f) => f.element),
    h(
      "div",
      { class: "form-actions" },
      h("button", { type: "submit", class: "button primary" }, "Filter"),
      h("a", { href: "/admin/audit" }, "Clear filters"),
    ),
  );

  let body: Node;
  try {
    const page = await unwrap(
      api.GET("/api/v1/admin/audit", {
        params: {
          query: {
            limit: 100,
            cursor: query.get("cursor") || undefined,
            actor: query.get("actor") || undefined,
            action: query.get("action") || undefined,
            entity_type: query.get("entity_type") || undefined,
            entity_id: query.get("entity_id") || undefined,
            organisation_id: query.get("organisation_id") || undefined,
          },
        },
        signal: context.signal,
      }),
    );
    const next = new URLSearchParams(query);
    if (page.next_cursor) next.set("cursor", page.next_cursor);
    body = h(
      "div",
      {},
      page.data.length > 0
        ? auditTable(page.data, organisationName)
        : h("p", { class: "empty-state" }, "No audit entries match these filters."),
      page.next_cursor
        ? h(
            "nav",
            { class: "pagination", "aria-label": "Audit log pages" },
            h("a", { class: "button secondary", href: `/admin/audit?${next}` }, "Older entries →"),
          )
        : null,
    );
  } catch (error) {
    if (context.signal.aborted) throw error;
    body = errorNotice(`The audit log could not be loaded. ${describeError(error)}`);
  }

  return {
    title: "Audit log",
    content: h("section", { class: "admin-audit-page" }, pageHeading("Audit log"), filters, body),
  };
}

function auditTable(events: AuditEventPublic[], organisationName: Map<string, string>): HTMLElement {
  return dataTable({
    label: "Audit entries",
    className: "audit-table",
    rows: events,
    rowAttributes: (e) => ({ "data-action": e.action, "data-entity": e.entity_type }),
    columns: [
      { label: "When", cell: (e) => formatDateTime(e.at) },
      {
        label: "Who",
        cell: (e) => [e.actor, e.actor_api_key_id ? h("span", { class: "muted block" }, "API key") : null],
      },
      { label: "Action", cell: (e) => e.action },
      {
        label: "Record",
        cell: (e) => [
          `${e.entity_type} `,
          h("code", {}, e.entity_id.slice(0, 8)),
          e.patient_mrn
            ? h("span", { class: "block", "data-mrn": e.patient_mrn }, `patient ${e.patient_mrn}`)
            : null,
        ],
      },
      { label: "Organisation", cell: (e) => organisationName.get(e.organisation_id) ?? "—" },
      { label: "From", cell: (e) => e.client_ip ?? "—" },
      { label: "Detail", cell: (e) => e.detail || "—" },
    ] satisfies Column<AuditEventPublic>[],
  });
}
