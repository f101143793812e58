import { h } from "../dom";
import type { Page } from "../router";
import { pageHeading } from "../ui";

export function notFoundPage(): Page {
  return {
    title: "Page not found",
    content: h(
      "section",
      {},
      pageHeading("Page not found"),
      h(
        "p",
        {},
        "There is no page at this address. ",
        h("a", { href: "/patients" }, "Go to the patient list"),
        ".",
      ),
    ),
  };
}
