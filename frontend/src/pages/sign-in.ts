/** Sign-in: email and password, errors in plain words, then on to where the user was going. */
import { describeError } from "../api/errors";
import { h, replaceChildren } from "../dom";
import type { Page } from "../router";
import { signIn } from "../session";
import { errorNotice } from "../ui";

export interface SignInOptions {
  /** Why the user is here, e.g. "Your session has ended." */
  notice: string | null;
  onSignedIn: () => void;
}

export function signInPage(options: SignInOptions): Page {
  const email = h("input", {
    id: "email",
    name: "email",
    type: "email",
    autocomplete: "username",
    required: true,
  });
  const password = h("input", {
    id: "password",
    name: "password",
    type: "password",
    autocomplete: "current-password",
    required: true,
  });
  const feedback = h("div", { class: "form-feedback" });
  const submit = h("button", { type: "submit", class: "button primary" }, "Sign in");

  if (options.notice)
    replaceChildren(feedback, h("p", { class: "notice info", role: "status" }, options.notice));

  async function onSubmit(event: Event): Promise<void> {
    event.preventDefault();
    if (!email.value.trim() || !password.value) {
      replaceChildren(feedback, errorNotice("Please enter both your email address and your password."));
      (email.value.trim() ? password : email).focus();
      return;
    }
    submit.disabled = true;
    submit.textContent = "Signing in…";
    replaceChildren(feedback);
    try {
      await signIn(email.value, password.value);
      options.onSignedIn();
    } catch (error) {
      replaceChildren(feedback, errorNotice(describeError(error)));
      password.select();
      password.focus();
    } finally {
      submit.disabled = false;
      submit.textContent = "Sign in";
    }
  }

  const form = h(
    "form",
    { class: "sign-in-form", novalidate: true, "aria-labelledby": "sign-in-title", onsubmit: onSubmit },
    h("h1", { id: "sign-in-title", tabindex: "-1" }, "Sign in to ArthroPlan"),
    h("p", { class: "muted" }, "Patient-specific planning of total hip and knee replacement."),
    feedback,
    h("div", { class: "field" }, h("label", { for: "email" }, "Email address"), email),
    h("div", { class: "field" }, h("label", { for: "password" }, "Password"), password),
    submit,
  );

  return { title: "Sign in", content: h("main", { id: "main", class: "sign-in-page" }, form) };
}
