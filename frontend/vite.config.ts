import { defineConfig } from "vite";

// The built SPA is served by FastAPI at "/" (same origin as /api), so `base` is "/".
// `npm run dev` proxies /api to a locally running `make run` for fast UI iteration.
export default defineConfig({
  base: "/",
  build: { outDir: "dist", emptyOutDir: true, sourcemap: true },
  server: { proxy: { "/api": "http://127.0.0.1:8000" } },
});
