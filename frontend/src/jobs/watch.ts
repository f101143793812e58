/**
 * Following a job to its end by polling GET /api/v1/jobs/{id}. The job row in the database is the
 * source of truth, so polling it is enough; brief network drops are ridden out.
 */
import { api, unwrap } from "../api/client";
import { describeError } from "../api/errors";
import { type JobPublic, TERMINAL_JOB_STATUSES } from "../api/types";

export interface WatchOptions {
  signal: AbortSignal;
  /** Called with every fresh copy of the job, including the last (terminal) one. */
  onUpdate: (job: JobPublic) => void;
  intervalMs?: number;
  /** Consecutive failed polls tolerated (a server restart, a network blip) before giving up. */
  maxFailures?: number;
}

export type WatchOutcome =
  | { kind: "finished"; job: JobPublic }
  | { kind: "lost-contact"; job: JobPublic; reason: string }
  | { kind: "abandoned" };

export function isTerminal(job: JobPublic): boolean {
  return TERMINAL_JOB_STATUSES.includes(job.status);
}

export async function watchJob(initial: JobPublic, options: WatchOptions): Promise<WatchOutcome> {
  const { signal, onUpdate, intervalMs = 400, maxFailures = 10 } = options;
  let job = initial;
  let failures = 0;
  onUpdate(job);
  while (!isTerminal(job)) {
    await sleep(intervalMs, signal);
    if (signal.aborted) return { kind: "abandoned" };
    try {
      job = await unwrap(api.GET("/api/v1/jobs/{job_id}", { params: { path: { job_id: job.id } }, signal }));
      failures = 0;
      onUpdate(job);
    } catch (error) {
      if (signal.aborted) return { kind: "abandoned" };
      failures += 1;
      if (failures >= maxFailures) return { kind: "lost-contact", job, reason: describeError(error) };
    }
  }
  return { kind: "finished", job };
}

/** The stored result of a succeeded job, or null if it cannot be read. */
export async function jobResult(
  job: JobPublic,
  signal: AbortSignal,
): Promise<Record<string, unknown> | null> {
  try {
    const stored = await unwrap(
      api.GET("/api/v1/jobs/{job_id}/result", { params: { path: { job_id: job.id } }, signal }),
    );
    return stored.result;
  } catch {
    return null;
  }
}

/** Resolves after ``milliseconds``, or at once when ``signal`` aborts (never rejects). */
export function sleep(milliseconds: number, signal: AbortSignal): Promise<void> {
  return new Promise((resolve) => {
    const timer = setTimeout(resolve, milliseconds);
    signal.addEventListener(
      "abort",
      () => {
        clearTimeout(timer);
        resolve();
      },
      { once: true },
    );
  });
}
