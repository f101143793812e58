/**
 * The access token lives in sessionStorage: it survives a page reload but not closing the tab,
 * and is never shared with other tabs or written to disk as a long-lived cookie would be.
 */
const KEY = "arthroplan.access_token";

export const tokenStore = {
  get(): string | null {
    return sessionStorage.getItem(KEY);
  },
  set(token: string): void {
    sessionStorage.setItem(KEY, token);
  },
  clear(): void {
    sessionStorage.removeItem(KEY);
  },
};
