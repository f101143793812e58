import { defineConfig } from "vite";

// The built SPA is served by FastAPI at "/" (same origin as /api), so `base` is "/".
// `npm run dev` proxies /api to a locally running `make run` for fast UI iteration.
export default defineConfig({
  base: "/",
  // Plotly (~4.8 MB) is its own lazily loaded chunk (src/plans/plotly.ts), so the size warning is
  // raised above it rather than silenced for the app's own code.
  build: { outDir: "dist", emptyOutDir: true, sourcemap: true, chunkSizeWarningLimit: 5000 },
  server: { proxy: { "/api": "http://127.0.0.1:8000" } },
});
