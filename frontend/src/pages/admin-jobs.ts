/**
 * Admin job monitor: every organisation's jobs with filters (status, kind, organisation, age),
 * refreshed every few seconds while the page is open, with cancel and retry; each job with its
 * plan and patient (links), start, duration and worker, and its sub-tasks (a knee job's parallel
 * placements) under it; and the workers (online, starting, not taking work or offline: the same
 * verdict as /health). Filters live in the URL so a reload keeps them. Below tablet-landscape width
 * each job is a card (the cells stack, labelled), so nothing is off-screen at 768 px.
 */
import { api, unwrap } from "../api/client";
import { describeError, plainWorkerError } from "../api/errors";
import type {
  AdminJobPublic,
  JobPublic,
  JobStatus,
  OrganisationPublic,
  SubtaskPublic,
  WorkerPublic,
} from "../api/types";
import { type Attributes, type Child, h, replaceChildren } from "../dom";
import { field } from "../forms";
import { loadOrganisations, organisationNames } from "../organisations";
import { type Page, type RouteContext, navigate } from "../router";
import { errorNotice, formatDateTime, pageHeading, statusBadge } from "../ui";
import { stepTitle } from "./plan";
import { type Column, dataTable } from "../table";

export const JOBS_REFRESH_MS = 3000;
const STATUSES: JobStatus[] = ["queued", "running", "succeeded", "failed", "cancelled"];
const AGES: [string, string][] = [
  ["", "Any age"],
  ["1", "Last hour"],
  ["24", "Last 24 hours"],
  ["168", "Last 7 days"],
];

/** What the page's parts share: the URL's filters, the areas refreshed in place, the names shown. */
interface JobsPageState {
  query: URLSearchParams;
  signal: AbortSignal;
  organisationName: Map<string, string>;
  jobsArea: HTMLElement;
  workersArea: HTMLElement;
  feedback: HTMLElement;
  refreshed: HTMLElement;
}

/** A job in the table: its own row, or (`subtasksOf`) the row holding its sub-tasks under it. */
type JobRow = { job: AdminJobPublic; subtasksOf?: true };

export async function adminJobsPage(context: RouteContext): Promise<Page> {
  const { organisations, kinds } = await loadFilterChoices(context.signal);
  const state: JobsPageState = {
    query: context.query,
    signal: context.signal,
    organisationName: organisationNames(organisations),
    jobsArea: h("div", { class: "jobs-area", "data-testid": "admin-jobs" }),
    workersArea: h("div", { class: "workers-area", "data-testid": "workers" }),
    feedback: h("div", { class: "form-feedback" }),
    refreshed: h("p", { class: "muted", "aria-live": "off" }),
  };
  const filters = filterForm(context.query, organisations, kinds);
  await refreshJobs(state);
  pollJobs(state);
  return {
    title: "Jobs",
    content: h(
      "section",
      { class: "admin-jobs-page" },
      pageHeading("Jobs"),
      h("h2", {}, "Workers"),
      state.workersArea,
      h("h2", {}, "All jobs"),
      filters,
      state.refreshed,
      state.feedback,
      state.jobsArea,
    ),
  };
}

/** The organisations and job kinds the filters offer (none of a list that cannot be read). */
async function loadFilterChoices(
  signal: AbortSignal,
): Promise<{ organisations: OrganisationPublic[]; kinds: string[] }> {
  const [organisations, kinds] = await Promise.all([
    loadOrganisations(signal),
    unwrap(api.GET("/api/v1/jobs/kinds", { signal }))
      .then((k) => k.map((kind) => kind.name))
      .catch(() => [] as string[]),
  ]);
  return { organisations, kinds };
}

/** A filter's select box, showing the URL's choice. */
function filterSelect(query: URLSearchParams, name: string, options: [string, string][]): HTMLSelectElement {
  return h(
    "select",
    { name },
    options.map(([value, label]) =>
      h("option", { value, selected: (query.get(name) ?? "") === value }, label),
    ),
  );
}

/** The filters (status, kind, organisation, age); a change puts them in the URL, which reloads the page. */
function filterForm(
  query: URLSearchParams,
  organisations: OrganisationPublic[],
  kinds: string[],
): HTMLElement {
  const status = field(
    "Status",
    filterSelect(query, "status", [["", "Any status"], ...STATUSES.map((s): [string, string] => [s, s])]),
  );
  const kind = field(
    "Kind",
    filterSelect(query, "kind", [
      ["", "Any kind"],
      ...kinds.map((k): [string, string] => [k, k.replace(/_/g, " ")]),
    ]),
  );
  const organisation = field(
    "Organisation",
    filterSelect(query, "organisation_id", [
      ["", "All organisations"],
      ...organisations.map((o): [string, string] => [o.id, o.name]),
    ]),
  );
  const age = field("Created", filterSelect(query, "max_age_hours", AGES));
  return h(
    "form",
    {
      class: "filter-form",
      role: "search",
      onsubmit: (event: Event) => event.preventDefault(),
      onchange: () => {
        const params = new URLSearchParams();
        for (const f of [status, kind, organisation, age])
          if (f.input.value) params.set(f.input.name, f.input.value);
        navigate(`/admin/jobs${params.size ? `?${params}` : ""}`, { replace: true });
      },
    },
    status.element,
    kind.element,
    organisation.element,
    age.element,
  );
}

/** Refresh every few seconds until the page is left. */
function pollJobs(state: JobsPageState): void {
  const timer = window.setInterval(() => void refreshJobs(state), JOBS_REFRESH_MS);
  state.signal.addEventListener("abort", () => window.clearInterval(timer), { once: true });
}

/** Reload the jobs (as the URL's filters say) and the workers into their areas. */
async function refreshJobs(state: JobsPageState): Promise<void> {
  const { query, signal } = state;
  try {
    const [jobs, workers] = await Promise.all([
      unwrap(
        api.GET("/api/v1/admin/jobs", {
          params: {
            query: {
              limit: 100,
              status: (query.get("status") as JobStatus | null) || undefined,
              kind: query.get("kind") || undefined,
              organisation_id: query.get("organisation_id") || undefined,
              max_age_hours: query.get("max_age_hours") ? Number(query.get("max_age_hours")) : undefined,
            },
          },
          signal,
        }),
      ),
      unwrap(api.GET("/api/v1/workers", { signal })),
    ]);
    replaceChildren(
      state.jobsArea,
      jobs.data.length > 0
        ? jobTable(state, jobs.data, jobs.count)
        : h("p", { class: "empty-state" }, "No jobs match these filters."),
    );
    replaceChildren(state.workersArea, workerList(workers));
    state.refreshed.textContent = `Updated ${new Date().toLocaleTimeString()}; refreshes every ${JOBS_REFRESH_MS / 1000} s.`;
  } catch (error) {
    if (signal.aborted) return;
    replaceChildren(state.jobsArea, errorNotice(`The jobs could not be loaded. ${describeError(error)}`));
  }
}

/** Cancel or retry a job, say how that went, and refresh. */
async function actOnJob(state: JobsPageState, job: JobPublic, action: "cancel" | "retry"): Promise<void> {
  try {
    if (action === "cancel")
      await unwrap(api.POST("/api/v1/admin/jobs/{job_id}/cancel", { params: { path: { job_id: job.id } } }));
    else await unwrap(api.POST("/api/v1/jobs/{job_id}/retry", { params: { path: { job_id: job.id } } }));
    replaceChildren(
      state.feedback,
      h(
        "p",
        { class: "notice success", role: "status" },
        `✓ ${action === "cancel" ? "Cancellation requested for" : "Retry started for"} job ${job.id.slice(0, 8)}.`,
      ),
    );
  } catch (error) {
    replaceChildren(
      state.feedback,
      errorNotice(
        `The job could not be ${action === "cancel" ? "cancelled" : "retried"}. ${describeError(error)}`,
      ),
    );
  }
  await refreshJobs(state);
}

/** A job's sub-tasks, fetched when its summary is opened. */
function subtaskDetails(job: AdminJobPublic): HTMLElement {
  const counts = job.subtasks!;
  const parts = (["succeeded", "running", "queued", "failed", "cancelled"] as const)
    .filter((s) => counts[s])
    .map((s) => `${counts[s]} ${s === "succeeded" ? "done" : s}`);
  const list = h("div", { class: "subtask-list" });
  const details = h(
    "details",
    { class: "subtasks", "data-testid": "subtasks" },
    h(
      "summary",
      {},
      `${counts.total} sub-tasks of job ${job.id.slice(0, 8)}: ${parts.join(", ")}`,
      counts.workers?.length ? ` · on ${counts.workers.join(", ")}` : "",
    ),
    list,
  );
  details.addEventListener("toggle", () => {
    if (!details.open || list.childElementCount) return;
    void unwrap(api.GET("/api/v1/admin/jobs/{job_id}/subtasks", { params: { path: { job_id: job.id } } }))
      .then((rows: SubtaskPublic[]) => replaceChildren(list, subtaskTable(job, rows)))
      .catch((error) =>
        replaceChildren(list, errorNotice(`The sub-tasks could not be loaded. ${describeError(error)}`)),
      );
  });
  return details;
}

/** The sub-tasks of a job: placement, status, tries, start, duration, worker. */
function subtaskTable(job: AdminJobPublic, rows: SubtaskPublic[]): HTMLElement {
  return dataTable({
    label: `Sub-tasks of job ${job.id.slice(0, 8)}`,
    className: "subtasks-table",
    rows,
    rowAttributes: (row) => ({ "data-subtask": String(row.position) }),
    columns: [
      {
        label: "Placement",
        numeric: true,
        rowHeader: true,
        cell: (row) => String(row.position + 1),
      },
      { label: "Status", cell: (row) => statusBadge(row.status) },
      { label: "Tries", numeric: true, cell: (row) => String(row.attempts) },
      { label: "Started", cell: (row) => formatTime(row.started_at) },
      {
        label: "Took",
        numeric: true,
        cell: (row) => duration(row.started_at, row.finished_at, null),
      },
      { label: "Worker", cell: (row) => row.worker_host ?? "—" },
    ] satisfies Column<SubtaskPublic>[],
  });
}

/** How many jobs there are, and their table (each job with sub-tasks followed by a row holding them). */
function jobTable(state: JobsPageState, jobs: AdminJobPublic[], count: number): HTMLElement {
  const rows: JobRow[] = jobs.flatMap((job) =>
    job.subtasks ? [{ job }, { job, subtasksOf: true as const }] : [{ job }],
  );
  return h(
    "div",
    {},
    h(
      "p",
      { class: "result-summary" },
      count > jobs.length
        ? `${count} jobs; showing the newest ${jobs.length}.`
        : `${count} ${count === 1 ? "job" : "jobs"}.`,
    ),
    dataTable({
      label: "Jobs",
      className: "jobs-table",
      rows,
      rowAttributes: jobRowAttributes,
      spanning: (row) => (row.subtasksOf ? { from: 0, content: subtaskDetails(row.job) } : null),
      columns: jobColumns(state),
    }),
  );
}

/** A job's row opens its plan (its links and buttons keep their own action); a sub-task row names its job. */
function jobRowAttributes(row: JobRow): Attributes {
  if (row.subtasksOf) return { class: "subtask-row", "data-parent-job-id": row.job.id };
  return {
    "data-job-id": row.job.id,
    "data-kind": row.job.kind,
    class: row.job.plan_id ? "clickable" : null,
    onclick: (event: Event) => {
      if (!row.job.plan_id || (event.target as HTMLElement).closest("a, button, summary")) return;
      navigate(`/plans/${row.job.plan_id}`);
    },
  };
}

/** A column of the jobs table whose cells carry their label (shown when the row stacks as a card). */
function labelled(
  label: string,
  cell: (job: AdminJobPublic) => ReturnType<Column<JobRow>["cell"]>,
  extra: Partial<Column<JobRow>> = {},
): Column<JobRow> {
  return {
    label,
    cell: (row) => cell(row.job),
    cellAttributes: () => ({ "data-label": label || extra.hiddenLabel || "" }),
    ...extra,
  };
}

function jobColumns(state: JobsPageState): Column<JobRow>[] {
  return [
    labelled("Job", (job) => h("code", {}, job.id.slice(0, 8)), { rowHeader: true }),
    labelled("Kind / step", (job) => [
      job.kind.replace(/_/g, " "),
      job.plan_step ? h("span", { class: "muted block" }, stepTitle(job.plan_step, job.kind)) : null,
    ]),
    labelled("Status", (job) => [
      statusBadge(job.status),
      ` ${Math.round((job.progress ?? 0) * 100)} %`,
      job.error
        ? h("span", { class: "muted block job-error" }, plainWorkerError(job.error).slice(0, 200))
        : null,
    ]),
    labelled("Plan / patient", planAndPatientLinks),
    labelled("Started", (job) =>
      job.started_at ? formatTime(job.started_at) : `queued since ${formatTime(job.created_at)}`,
    ),
    labelled("Duration", (job) => duration(job.started_at, job.finished_at, job.duration_s), {
      numeric: true,
    }),
    labelled("Worker", (job) => job.worker_host ?? "—"),
    labelled(
      "Organisation",
      (job) => state.organisationName.get(job.organisation_id) ?? job.organisation_id.slice(0, 8),
      { wideOnly: true },
    ),
    labelled("", (job) => jobActions(state, job), { hiddenLabel: "Actions" }),
  ];
}

/** Links to a job's plan and patient. */
function planAndPatientLinks(job: AdminJobPublic): Child {
  return [
    job.plan_id
      ? h("a", { href: `/plans/${job.plan_id}`, "aria-label": `Plan of job ${job.id.slice(0, 8)}` }, "Plan")
      : h("span", { class: "muted" }, "no plan"),
    job.patient_id
      ? h("a", { class: "block", href: `/patients/${job.patient_id}` }, job.patient_mrn ?? "Patient")
      : null,
  ];
}

/** Cancel (a queued or running job) or retry (a failed or cancelled one). */
function jobActions(state: JobsPageState, job: AdminJobPublic): HTMLElement {
  const button = (action: "cancel" | "retry", look: string, text: string) =>
    h(
      "button",
      {
        type: "button",
        class: `button ${look}`,
        "aria-label": `${text} job ${job.id.slice(0, 8)}`,
        onclick: () => void actOnJob(state, job, action),
      },
      text,
    );
  return h(
    "div",
    { class: "row-actions" },
    ["queued", "running"].includes(job.status) ? button("cancel", "danger", "Cancel") : null,
    ["failed", "cancelled"].includes(job.status) ? button("retry", "secondary", "Retry") : null,
  );
}

/** A time of day with seconds (a job's start), or "—". */
function formatTime(iso: string | null | undefined): string {
  if (!iso) return "—";
  const date = new Date(iso);
  return Number.isNaN(date.getTime())
    ? iso
    : date.toLocaleString(undefined, { dateStyle: "short", timeStyle: "medium" });
}

/** How long a job took (or has been running), in s or min. */
function duration(
  started: string | null | undefined,
  finished: string | null | undefined,
  stored: number | null | undefined,
): string {
  const seconds =
    stored ??
    (started
      ? ((finished ? new Date(finished).getTime() : Date.now()) - new Date(started).getTime()) / 1000
      : null);
  if (seconds === null || Number.isNaN(seconds)) return "—";
  const text = seconds < 90 ? `${seconds.toFixed(1)} s` : `${(seconds / 60).toFixed(1)} min`;
  return finished || stored != null ? text : `${text} so far`;
}

const WORKER_LOOK: Record<WorkerPublic["state"], [string, string]> = {
  online: ["status-succeeded", "● Online"],
  starting: ["status-running", "◐ Starting"],
  "not taking work": ["status-failed", "✕ Not taking work"],
  offline: ["status-failed", "○ Offline"],
};

function workerList(workers: WorkerPublic[]): HTMLElement {
  if (workers.length === 0)
    return errorNotice("No worker has reported in: calculations will wait in the queue until one starts.");
  return h(
    "ul",
    { class: "worker-list" },
    workers.map((w) =>
      h(
        "li",
        { "data-worker": w.hostname, "data-online": w.online ? "true" : "false" },
        h("strong", {}, w.hostname),
        " ",
        h(
          "span",
          { class: `badge ${WORKER_LOOK[w.state][0]}`, "data-state": w.state },
          WORKER_LOOK[w.state][1],
        ),
        w.problem ? h("span", { class: "block worker-problem" }, `It ${w.problem}.`) : null,
        ` · queues: ${w.queues.join(", ") || "none"} · ${w.concurrency} process${w.concurrency === 1 ? "" : "es"} · last seen ${formatDateTime(w.last_seen)} · version ${w.code_version}`,
      ),
    ),
  );
}
