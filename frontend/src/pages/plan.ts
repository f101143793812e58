/**
 * A plan: while it runs, the overall progress and a live card per job (polled every second, until
 * the plan ends or the user leaves); once it has succeeded, the contour maps, optima table, tilt
 * study, predicted motions (hip part), the knee part's placement, indices and sensitivity, and the
 * PDF report. A failed plan says which step failed and why.
 */
import { api, unwrap } from "../api/client";
import { describeError, plainWorkerError } from "../api/errors";
import type { PlotlyStatic } from "plotly.js-dist-min";

import {
  type JobPublic,
  type PlanCupResult,
  type PlanPublic,
  type PlanResult,
  RESULT_PLAN_STATUSES,
  TERMINAL_PLAN_STATUSES,
} from "../api/types";
import { h, replaceChildren } from "../dom";
import { clearShownFlash } from "../flash";
import { progressCard, type ProgressCard } from "../jobs/progress-card";
import { sleep } from "../jobs/watch";
import { contourMaps } from "../plans/contour-maps";
import { kneeResultView } from "../plans/knee-views";
import { limitingInstants, motionView } from "../plans/motion-view";
import { recordedView } from "../plans/recorded-view";
import { loadPlotly } from "../plans/plotly";
import { recommendationCard } from "../plans/recommendation";
import { optimaTable, tiltPlot } from "../plans/result-views";
import { spinopelvicSummary } from "../plans/spinopelvic";
import type { Page, RouteContext } from "../router";
import { tokenStore } from "../api/token-store";
import { errorNotice, formatDateTime, loadingNotice, pageHeading, statusBadge } from "../ui";

export const PLAN_POLL_INTERVAL_MS = 1000;
const MAX_POLL_FAILURES = 10;

/** A plan step in words: "predict:sit-to-stand" → "Prediction of sit-to-stand". */
export function stepTitle(step: string | null | undefined, kind: string): string {
  if (!step) return kind.replace(/_/g, " ");
  const [what, name] = [step.split(":")[0], step.split(":").slice(1).join(":")];
  if (what === "predict") return `Predicting the ${name} motion`;
  if (what === "inverse") return `Hip forces from the recorded ${name}`;
  if (what === "cup") return "Finding the cup orientation (all activities)";
  if (step === "knee:evaluation") return "Knee: predicting the sit-to-stand and the knee's loads";
  if (step === "knee:sensitivity") return "Knee: effect of each placement change (24 cases)";
  if (step === "knee:placement") return "Knee: finding the component placement";
  return step;
}

/** The plan page's parts that follow the plan, and the plan as last read. */
interface PlanView {
  planId: string;
  plan: PlanPublic;
  signal: AbortSignal;
  overallBar: HTMLProgressElement;
  overallPercent: HTMLElement;
  overallMessage: HTMLElement;
  overallBadge: HTMLElement;
  cancel: HTMLButtonElement;
  steps: HTMLDetailsElement;
  jobList: HTMLElement;
  outcome: HTMLElement;
  results: HTMLElement;
  cards: Map<string, ProgressCard>;
  patientLink: HTMLAnchorElement;
}

export async function planPage(context: RouteContext): Promise<Page> {
  const [planId] = context.params;
  let plan: PlanPublic;
  try {
    plan = await unwrap(
      api.GET("/api/v1/plans/{plan_id}", { params: { path: { plan_id: planId } }, signal: context.signal }),
    );
  } catch (error) {
    if (context.signal.aborted) throw error;
    return {
      title: "Plan not available",
      content: h("section", {}, pageHeading("Plan not available"), errorNotice(describeError(error))),
    };
  }
  const view = planView(planId, plan, context.signal);
  wireCancel(view);
  renderPlan(view, plan);
  void followPlan(view);
  return { title: plan.name ? `Plan ${plan.name}` : "Plan", content: planLayout(view, plan) };
}

/** The page's parts for `plan`, before its first rendering. */
function planView(planId: string, plan: PlanPublic, signal: AbortSignal): PlanView {
  const jobList = h("div", { class: "plan-jobs" });
  return {
    planId,
    plan,
    signal,
    overallBar: h("progress", {
      max: "1",
      value: "0",
      "aria-label": "Overall progress",
      "data-testid": "plan-progress",
    }),
    overallPercent: h("span", { class: "progress-percent", "data-testid": "plan-percent" }),
    overallMessage: h("p", { class: "progress-message" }),
    overallBadge: h("span", { "data-testid": "plan-status" }),
    cancel: h("button", { type: "button", class: "button danger" }, "Cancel plan"),
    jobList,
    outcome: h("div", { class: "plan-outcome" }),
    results: h("div", { class: "plan-results" }),
    cards: new Map(),
    patientLink: patientLink(plan),
    steps: h(
      "details",
      { class: "plan-steps", open: !RESULT_PLAN_STATUSES.includes(plan.status) },
      h("summary", {}, "Calculation steps"),
      jobList,
    ),
  };
}

/** A link to the plan's patient, reading the patient's MRN once it is known (the plan carries only the id). */
function patientLink(plan: PlanPublic): HTMLAnchorElement {
  const link = h("a", { href: `/patients/${plan.patient_id}` }, "the patient's page");
  void unwrap(api.GET("/api/v1/patients/{patient_id}", { params: { path: { patient_id: plan.patient_id } } }))
    .then((patient) => {
      link.textContent = `patient ${patient.external_id}`;
    })
    .catch(() => undefined);
  return link;
}

/** The page: heading, the patient, the overall progress with its cancel button, the steps, the outcome. */
function planLayout(view: PlanView, plan: PlanPublic): HTMLElement {
  return h(
    "section",
    { class: "plan-page" },
    pageHeading(
      plan.name ? `Plan ${plan.name}` : "Plan",
      h("a", { class: "button secondary", href: `/patients/${plan.patient_id}` }, "Back to patient"),
    ),
    h(
      "p",
      { class: "muted" },
      `Created ${formatDateTime(plan.created_at)}. `,
      "Patient: ",
      view.patientLink,
      ".",
    ),
    h(
      "div",
      { class: "job-card plan-overall" },
      h("p", { class: "job-title" }, h("span", {}, "Overall progress"), view.overallBadge),
      h("div", { class: "progress-row" }, view.overallBar, view.overallPercent),
      view.overallMessage,
      view.cancel,
    ),
    view.steps,
    view.outcome,
    view.results,
  );
}

/** Cancel the plan once confirmed; the answer is rendered as the plan's new state. */
function wireCancel(view: PlanView): void {
  const { cancel } = view;
  cancel.addEventListener("click", async () => {
    if (!window.confirm("Cancel this plan? Running calculations stop and no result is stored.")) return;
    cancel.disabled = true;
    try {
      renderPlan(
        view,
        await unwrap(
          api.POST("/api/v1/plans/{plan_id}/cancel", { params: { path: { plan_id: view.planId } } }),
        ),
      );
    } catch (error) {
      replaceChildren(view.outcome, errorNotice(`The plan could not be cancelled. ${describeError(error)}`));
      cancel.disabled = false;
    }
  });
}

/** Show `current`: status, overall progress, the cancel button while it runs, and a card per job. */
function renderPlan(view: PlanView, current: PlanPublic): void {
  // Once the result is in, the steps fold away: the maps are what the surgeon came for.
  if (RESULT_PLAN_STATUSES.includes(current.status) && !RESULT_PLAN_STATUSES.includes(view.plan.status))
    view.steps.open = false;
  view.plan = current;
  replaceChildren(view.overallBadge, statusBadge(current.status));
  const fraction = Math.min(1, Math.max(0, current.progress));
  view.overallBar.value = fraction;
  view.overallPercent.textContent = `${Math.round(fraction * 100)} %`;
  view.overallMessage.textContent = current.status === "running" ? current.progress_message : "";
  view.overallMessage.hidden = view.overallMessage.textContent === "";
  view.cancel.hidden = TERMINAL_PLAN_STATUSES.includes(current.status);
  for (const job of current.jobs) {
    let card = view.cards.get(job.id);
    if (!card) {
      const title = stepTitle(job.plan_step, job.kind);
      card = progressCard({ title, succeeded: "Done.", failed: `${title} failed` });
      card.element.dataset.planStep = job.plan_step ?? "";
      view.cards.set(job.id, card);
      view.jobList.append(card.element);
    }
    card.update(job);
  }
}

/** Why a plan has no result: cancelled, or the failed step and its reason. */
function explainFailure(view: PlanView, current: PlanPublic): void {
  const failed = current.jobs.filter((job: JobPublic) => job.status === "failed");
  if (current.status === "cancelled") {
    replaceChildren(
      view.outcome,
      h("p", { class: "notice info", role: "status" }, "■ This plan was cancelled; it has no result."),
    );
    return;
  }
  replaceChildren(
    view.outcome,
    errorNotice(
      failed.length > 0
        ? `The plan failed at the step “${stepTitle(failed[0].plan_step, failed[0].kind)}”: ${plainWorkerError(failed[0].error)}`
        : `The plan failed: ${current.progress_message || "no step reported a reason."}`,
      h("p", {}, "You can start a new plan with changed settings from ", view.patientLink, "."),
    ),
  );
}

/** Poll the plan every second until it ends (or the page is left), then show its results or why it has none. */
async function followPlan(view: PlanView): Promise<void> {
  const { signal } = view;
  let failures = 0;
  while (!TERMINAL_PLAN_STATUSES.includes(view.plan.status)) {
    await sleep(PLAN_POLL_INTERVAL_MS, signal);
    if (signal.aborted) return;
    try {
      renderPlan(
        view,
        await unwrap(
          api.GET("/api/v1/plans/{plan_id}", { params: { path: { plan_id: view.planId } }, signal }),
        ),
      );
      if (failures >= MAX_POLL_FAILURES) replaceChildren(view.outcome); // contact is back: the notice goes
      failures = 0;
    } catch (error) {
      if (signal.aborted) return;
      failures += 1;
      if (failures >= MAX_POLL_FAILURES) {
        // the server may be restarting (its supervisor brings it back): say so, and keep trying,
        // less often, so the page picks the plan up again without a reload
        replaceChildren(view.outcome, lostContactNotice(error));
        await sleep(Math.min(failures, 10) * PLAN_POLL_INTERVAL_MS, signal);
      }
    }
  }
  clearShownFlash(); // "Planning started…" no longer holds
  if (RESULT_PLAN_STATUSES.includes(view.plan.status)) await showResults(view.planId, view.results, signal);
  else explainFailure(view, view.plan);
}

function lostContactNotice(error: unknown): HTMLElement {
  return errorNotice(
    `Lost contact with the server while following the plan; still trying. ${describeError(error)}`,
    h("button", { type: "button", class: "button secondary", onclick: () => location.reload() }, "Reload"),
  );
}

async function showResults(planId: string, container: HTMLElement, signal: AbortSignal): Promise<void> {
  replaceChildren(container, loadingNotice("Loading the results…"));
  let result;
  let Plotly;
  try {
    [result, Plotly] = await Promise.all([
      // the full view (the default; `view=summary` is the integrators' few-kB form)
      unwrap(
        api.GET("/api/v1/plans/{plan_id}/result", {
          params: { path: { plan_id: planId }, query: { view: "full" } },
          signal,
        }),
      ).then((full) => full as PlanResult),
      loadPlotly(),
    ]);
  } catch (error) {
    if (signal.aborted) return;
    replaceChildren(container, errorNotice(`The results could not be loaded. ${describeError(error)}`));
    return;
  }
  if (signal.aborted) return;
  const report = h("button", { type: "button", class: "button primary" }, "Download the PDF report");
  const reportStatus = h("span", { class: "muted", role: "status" });
  report.addEventListener("click", () => void downloadReport(planId, report, reportStatus));

  replaceChildren(
    container,
    result.review_reason
      ? h(
          "p",
          { class: "notice warning", role: "status", "data-testid": "plan-needs-review" },
          `⚠ Needs review before use: ${result.review_reason}`,
        )
      : null,
    result.cup
      ? recommendationCard(result.recommendation, result.cup.combined, result.cup.mobility_effect)
      : null,
    h("div", { class: "report-actions" }, report, reportStatus),
    result.cup ? hipResults(Plotly, result, result.cup, signal) : null,
    result.knee ? kneeResultView(Plotly, result.knee, signal) : null,
  );
}

function hipResults(
  Plotly: PlotlyStatic,
  result: PlanResult,
  cup: PlanCupResult,
  signal: AbortSignal,
): HTMLElement[] {
  const rows = result.optima_table;
  const motions = result.predicted_motions;
  const recorded = result.recorded_motions ?? {};
  const maps = contourMaps(Plotly, cup.combined, signal);
  return [
    h("h2", {}, "Cup orientation maps"),
    h("p", { class: "muted" }, `All activities combined: ${(cup.combined.activities ?? []).join(", ")}.`),
    maps.element,
    h("h2", {}, "All optima, per activity"),
    optimaTable(rows, cup.combined.thresholds),
    ...[spinopelvicSummary(cup)].filter((element): element is HTMLElement => element !== null),
    ...(cup.tilt_sweep ? [h("h2", {}, "Pelvic tilt study"), tiltPlot(Plotly, cup.tilt_sweep, signal)] : []),
    ...(Object.keys(motions).length > 0
      ? [
          h("h2", {}, "Predicted motions"),
          ...Object.entries(motions).map(([name, motion]) =>
            motionView(Plotly, name, motion, limitingInstants(name, rows), signal),
          ),
        ]
      : []),
    ...(Object.keys(recorded).length > 0
      ? [
          h("h2", {}, "Recorded motions"),
          ...Object.entries(recorded).map(([name, motion]) => recordedView(name, motion)),
        ]
      : []),
  ];
}

/** The report needs the bearer token, so it is fetched and handed to the browser as a file. */
async function downloadReport(planId: string, button: HTMLButtonElement, status: HTMLElement): Promise<void> {
  button.disabled = true;
  status.textContent = "Preparing the report…";
  try {
    const response = await fetch(`/api/v1/plans/${planId}/report.pdf`, {
      headers: { Authorization: `Bearer ${tokenStore.get() ?? ""}` },
    });
    if (!response.ok) throw new Error(String(response.status));
    const blob = await response.blob();
    // the server's name (plan id and date, no patient identifier), so API and UI files match
    const disposition = response.headers.get("Content-Disposition") ?? "";
    const filename = /filename="([^"]+)"/.exec(disposition)?.[1] ?? `arthroplan-plan-${planId}.pdf`;
    const url = URL.createObjectURL(blob);
    const link = h("a", { href: url, download: filename });
    document.body.append(link);
    link.click();
    link.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
    status.textContent = "Report downloaded.";
  } catch {
    status.textContent = "⚠ The report could not be downloaded. Please try again.";
  } finally {
    button.disabled = false;
  }
}
