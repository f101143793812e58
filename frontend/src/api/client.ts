/**
 * The typed API client: openapi-fetch over the paths generated from openapi/openapi.json.
 * Every request carries the bearer token; a 401 on an authenticated call means the session
 * expired, which the app handles in one place (back to sign-in with an explanation).
 */
import createClient, { type Middleware } from "openapi-fetch";

import { ApiProblem, UNREACHABLE, problemFromResponse } from "./errors";
import type { paths } from "./schema";
import { tokenStore } from "./token-store";

// Same origin as the page: the paths in the spec already start with /api/v1.
export const api = createClient<paths>({ baseUrl: "" });

let handleExpiredSession: () => void = () => undefined;

export function onExpiredSession(handler: () => void): void {
  handleExpiredSession = handler;
}

const bearerAuth: Middleware = {
  onRequest({ request }) {
    const token = tokenStore.get();
    if (token) request.headers.set("Authorization", `Bearer ${token}`);
    return request;
  },
  onResponse({ request, response }) {
    const isSignIn = new URL(request.url).pathname.endsWith("/auth/token");
    if (response.status === 401 && !isSignIn && tokenStore.get()) handleExpiredSession();
    return response;
  },
};
api.use(bearerAuth);

/**
 * Await an openapi-fetch call and return its data, or throw an ApiProblem whose message is fit
 * for the screen (including "server unreachable" when fetch itself fails).
 */
export async function unwrap<D, E>(
  pending: Promise<{ data?: D; error?: E; response: Response }>,
): Promise<D> {
  let result: { data?: D; error?: E; response: Response };
  try {
    result = await pending;
  } catch (error) {
    if (error instanceof TypeError) throw new ApiProblem(0, UNREACHABLE);
    throw error; // an AbortError from navigating away is the caller's business
  }
  if (!result.response.ok) throw problemFromResponse(result.response, result.error);
  return result.data as D;
}
