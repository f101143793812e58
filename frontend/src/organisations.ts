/**
 * The organisations an admin page offers: the list (empty when it cannot be read, so the page still
 * works for its own organisation), the names by id for the tables, and the select box of the forms.
 */
import { api, unwrap } from "./api/client";
import type { OrganisationPublic } from "./api/types";
import { h } from "./dom";

/** Every organisation the signed-in admin may see; none when the list cannot be read. */
export function loadOrganisations(signal: AbortSignal): Promise<OrganisationPublic[]> {
  return unwrap(api.GET("/api/v1/organisations", { signal }))
    .then((p) => p.data)
    .catch(() => [] as OrganisationPublic[]);
}

/** Organisation id → name, for table cells. */
export function organisationNames(organisations: OrganisationPublic[]): Map<string, string> {
  return new Map(organisations.map((o) => [o.id, o.name]));
}

/** A select named ``organisation_id``: first ``noneLabel`` (value ""), then each organisation. */
export function organisationSelect(
  organisations: OrganisationPublic[],
  noneLabel: string,
  selected: string | null = null,
): HTMLSelectElement {
  return h(
    "select",
    { name: "organisation_id" },
    h("option", { value: "" }, noneLabel),
    organisations.map((o) => h("option", { value: o.id, selected: selected === o.id }, o.name)),
  );
}
