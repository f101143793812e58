/**
 * Admin: the user accounts — list, create (with role and organisation), change role, deactivate
 * and re-activate. Accounts are never deleted: the audit log keeps naming their actions.
 */
import { api, unwrap } from "../api/client";
import { describeError } from "../api/errors";
import type { OrganisationPublic, Role, UserCreate, UserPublic } from "../api/types";
import { h, replaceChildren } from "../dom";
import { type Field, failureNotice, field } from "../forms";
import type { Page, RouteContext } from "../router";
import { loadOrganisations, organisationNames, organisationSelect } from "../organisations";
import { roleLabel } from "../shell";
import { errorNotice, pageHeading } from "../ui";
import { type Column, dataTable } from "../table";

const ROLES: Role[] = ["surgeon", "admin"];

export async function usersPage(context: RouteContext): Promise<Page> {
  const organisations = await loadOrganisations(context.signal);
  const organisationName = organisationNames(organisations);
  const listArea = h("div", {});
  const feedback = h("div", { class: "form-feedback" });

  async function refresh(): Promise<void> {
    try {
      const users = await unwrap(api.GET("/api/v1/users", { signal: context.signal }));
      replaceChildren(listArea, userTable(users.data));
    } catch (error) {
      if (context.signal.aborted) return;
      replaceChildren(listArea, errorNotice(`The users could not be loaded. ${describeError(error)}`));
    }
  }

  async function update(
    user: UserPublic,
    body: { role?: Role; is_active?: boolean },
    done: string,
  ): Promise<void> {
    try {
      await unwrap(api.PATCH("/api/v1/users/{user_id}", { params: { path: { user_id: user.id } }, body }));
      replaceChildren(feedback, h("p", { class: "notice success", role: "status" }, `✓ ${done}`));
    } catch (error) {
      replaceChildren(feedback, errorNotice(`${user.email} was not changed. ${describeError(error)}`));
    }
    await refresh();
  }

  function roleSelect(user: UserPublic): HTMLSelectElement {
    const role = h(
      "select",
      { "aria-label": `Role of ${user.email}` },
      ROLES.map((r) => h("option", { value: r, selected: r === user.role }, roleLabel(r))),
    );
    role.addEventListener(
      "change",
      () =>
        void update(
          user,
          { role: role.value as Role },
          `${user.email} is now ${roleLabel(role.value as Role).toLowerCase()}.`,
        ),
    );
    return role;
  }

  function userTable(users: UserPublic[]): HTMLElement {
    return dataTable({
      label: "Users",
      className: "users-table",
      rows: users,
      rowAttributes: (user) => ({ "data-user": user.email }),
      columns: [
        { label: "Email", rowHeader: true, cell: (user) => user.email },
        { label: "Name", cell: (user) => user.full_name || "—" },
        {
          label: "Organisation",
          cell: (user) => user.organisation_name ?? organisationName.get(user.organisation_id) ?? "—",
        },
        { label: "Role", cell: (user) => roleSelect(user) },
        {
          label: "Status",
          cellAttributes: (user) => ({ "data-active": user.is_active ? "true" : "false" }),
          cell: (user) => (user.is_active ? "✓ Active" : "■ Deactivated"),
        },
        {
          label: "",
          hiddenLabel: "Actions",
          cell: (user) =>
            h(
              "button",
              {
                type: "button",
                class: user.is_active ? "button danger" : "button secondary",
                onclick: () =>
                  void update(
                    user,
                    { is_active: !user.is_active },
                    `${user.email} ${user.is_active ? "deactivated" : "re-activated"}.`,
                  ),
              },
              user.is_active ? `Deactivate` : `Re-activate`,
              h("span", { class: "visually-hidden" }, ` ${user.email}`),
            ),
        },
      ] satisfies Column<UserPublic>[],
    });
  }

  await refresh();
  return {
    title: "Users",
    content: h(
      "section",
      { class: "admin-users-page" },
      pageHeading("Users"),
      feedback,
      createUserForm(organisations, async (created) => {
        replaceChildren(
          feedback,
          h("p", { class: "notice success", role: "status" }, `✓ Account ${created.email} created.`),
        );
        await refresh();
      }),
      h("h2", {}, "Accounts"),
      listArea,
    ),
  };
}

function createUserForm(
  organisations: OrganisationPublic[],
  onCreated: (user: UserPublic) => Promise<void>,
): HTMLElement {
  const email = field("Email address", h("input", { type: "email", autocomplete: "off", name: "email" }));
  const fullName = field("Full name", h("input", { type: "text", name: "full_name", maxlength: 200 }));
  const password = field(
    "Initial password",
    h("input", { type: "password", autocomplete: "new-password", name: "password" }),
    {
      hint: "At least 10 characters; tell the person to change it.",
    },
  );
  const role = field(
    "Role",
    h(
      "select",
      { name: "role" },
      ROLES.map((r) => h("option", { value: r }, roleLabel(r))),
    ),
  );
  const organisation = field("Organisation", organisationSelect(organisations, "My organisation"));
  const fields = new Map<string, Field>([
    ["email", email],
    ["full_name", fullName],
    ["password", password],
    ["role", role],
    ["organisation_id", organisation],
  ]);
  const feedback = h("div", { class: "form-feedback" });
  const form = h(
    "form",
    {
      class: "panel",
      novalidate: true,
      onsubmit: async (event: Event) => {
        event.preventDefault();
        replaceChildren(feedback);
        const body: UserCreate = {
          email: email.input.value.trim(),
          full_name: fullName.input.value.trim(),
          password: password.input.value,
          role: role.input.value as Role,
          organisation_id: organisation.input.value || null,
        };
        try {
          const created = await unwrap(api.POST("/api/v1/users", { body }));
          form.reset();
          for (const f of fields.values()) f.showError(null);
          await onCreated(created);
        } catch (error) {
          replaceChildren(
            feedback,
            failureNotice(error, fields, "The account was not created.", "Correct the fields marked ⚠."),
          );
        }
      },
    },
    h("h2", {}, "New account"),
    feedback,
    h(
      "div",
      { class: "field-grid" },
      [...fields.values()].map((f) => f.element),
    ),
    h(
      "div",
      { class: "form-actions" },
      h("button", { type: "submit", class: "button primary" }, "Create account"),
    ),
  );
  return form;
}
