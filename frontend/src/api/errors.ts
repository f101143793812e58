/**
 * Turning failed API calls into sentences a surgeon can act on.
 *
 * The API answers errors as FastAPI does: `{"detail": "text"}` for 401/404/409/413 and, for a
 * rejected body (422), `{"detail": [{"loc": ["body", "height_m"], "msg": "...", "type": "..."}]}`.
 * A refusal about one field with another status carries its `loc` beside the text:
 * `{"detail": "a patient with MRN 'X' already exists", "loc": ["body", "external_id"]}`.
 * Field messages are kept per field so forms can show each next to its input; nothing here ever
 * shows a stack trace or raw JSON.
 */

export class ApiProblem extends Error {
  /** HTTP status, or 0 when the server could not be reached at all. */
  readonly status: number;
  /** Messages keyed by body field name (e.g. "height_m"), for inline display. */
  readonly fieldErrors: ReadonlyMap<string, string>;

  constructor(status: number, message: string, fieldErrors: Map<string, string> = new Map()) {
    super(message);
    this.name = "ApiProblem";
    this.status = status;
    this.fieldErrors = fieldErrors;
  }
}

interface ValidationIssue {
  loc?: (string | number)[];
  msg?: string;
}

/** The API's "Field required" in plain words (also said by the forms before sending). */
export const FIELD_REQUIRED = "This field is required.";

/** The summary of a refusal whose messages are all at their fields (the API's 422, or the form's own). */
export const FIELDS_NEED_CORRECTING = "Some fields need correcting. See the messages next to them.";

const GENERIC_BY_STATUS: Record<number, string> = {
  400: "The request could not be processed. Please check what you entered.",
  401: "Your session has ended. Please sign in again.",
  403: "Your account is not allowed to do this. Ask your administrator if you need access.",
  404: "This record could not be found. It may have been deleted.",
  409: "This conflicts with an existing record.",
  413: "What you sent is too large for the server to accept.",
  422: FIELDS_NEED_CORRECTING,
  429: "Too many requests in a short time. Please wait a moment and try again.",
  503: "ArthroPlan is temporarily unavailable. Please try again in a minute.",
};

const SERVER_FAULT =
  "The server ran into a problem and could not finish this request. Please try again; " +
  "if it keeps happening, contact your administrator.";

export const UNREACHABLE =
  "The ArthroPlan server could not be reached. Check your network connection and try again.";

/**
 * The API's own message for a field, tidied into a sentence. Its wording is kept ("Input should be
 * less than or equal to 2.3"): it is already plain, and the form adds the field's unit.
 */
export function plainFieldMessage(message: string): string {
  const text = message.replace(/^Value error,\s*/i, "").trim();
  if (/^field required$/i.test(text)) return FIELD_REQUIRED;
  if (/^string should have at least 1 character$/i.test(text)) return FIELD_REQUIRED;
  const sentence = text.charAt(0).toUpperCase() + text.slice(1);
  return /[.!?]$/.test(sentence) ? sentence : `${sentence}.`;
}

/** The field an issue is about: the path inside the body, "" for whole-body problems. */
function fieldOf(issue: ValidationIssue): string {
  const loc = issue.loc ?? [];
  const inside = loc[0] === "body" || loc[0] === "query" || loc[0] === "path" ? loc.slice(1) : loc;
  return inside.map(String).join(".");
}

/**
 * Build the problem for a non-2xx response. `errorBody` is the parsed JSON (openapi-fetch's
 * `error`), which may be anything, including a plain-text proxy error page.
 */
export function problemFromResponse(response: Response, errorBody: unknown): ApiProblem {
  const status = response.status;
  const body = errorBody as { detail?: unknown; loc?: unknown } | null | undefined;
  const detail = body?.detail;

  if (status === 422 && Array.isArray(detail)) {
    const fieldErrors = new Map<string, string>();
    const general: string[] = [];
    for (const issue of detail as ValidationIssue[]) {
      const field = fieldOf(issue);
      const message = plainFieldMessage(issue.msg ?? "This value is not accepted.");
      if (field === "") general.push(message);
      else if (!fieldErrors.has(field)) fieldErrors.set(field, message);
    }
    const summary = general.length > 0 ? general.join(" ") : GENERIC_BY_STATUS[422];
    return new ApiProblem(status, summary, fieldErrors);
  }

  if (status >= 500 && status !== 503) return new ApiProblem(status, SERVER_FAULT);

  if (typeof detail === "string" && isReadable(detail)) {
    const message = ensureSentence(capitalise(detail));
    const field = Array.isArray(body?.loc) ? fieldOf({ loc: body.loc as (string | number)[] }) : "";
    return new ApiProblem(status, message, field ? new Map([[field, message]]) : new Map());
  }
  return new ApiProblem(status, GENERIC_BY_STATUS[status] ?? `The request was refused (error ${status}).`);
}

/** Short, human-written details are shown; anything long or code-like gets our own wording. */
function isReadable(detail: string): boolean {
  return detail.trim().length > 0 && detail.length <= 300 && !/Traceback|[{}<>]/.test(detail);
}

function capitalise(text: string): string {
  const trimmed = text.trim();
  return trimmed.charAt(0).toUpperCase() + trimmed.slice(1);
}

function ensureSentence(text: string): string {
  const trimmed = text.trim();
  return /[.!?]$/.test(trimmed) ? trimmed : `${trimmed}.`;
}

/** Whatever was thrown, as a message fit for the screen. */
export function describeError(error: unknown): string {
  if (error instanceof ApiProblem) return error.message;
  // fetch() rejects with a TypeError when the network or server is down.
  if (error instanceof TypeError) return UNREACHABLE;
  return "Something unexpected went wrong in the page. Please reload it and try again.";
}

/**
 * A worker's failure message, fit for a surgeon: the last line of a traceback, without the
 * exception class name, and file paths of the worker's scratch folders shortened to the file name
 * ("ValueError: /tmp/x/motion_upload_id/bad.mot: no 'endheader' line" → "bad.mot: no 'endheader' line").
 */
export function plainWorkerError(error: string | null | undefined): string {
  if (!error || !error.trim()) return "the worker did not say why.";
  const lines = error
    .trim()
    .split("\n")
    .filter((line) => line.trim() !== "");
  let text = lines[lines.length - 1].trim();
  text = text.replace(/^(?:[A-Za-z_][\w.]*(?:Error|Exception|Failure)):\s*/, "");
  text = text.replace(/(?:\/[\w.@+-]+)+\/([\w.@+-]+)/g, "$1");
  // A leading file name keeps its spelling ("walking.mot"); a leading word gets a capital.
  const startsWithFile = /^[\w@+-]+\.\w+/.test(text);
  return ensureSentence(startsWithFile ? text : capitalise(text));
}
