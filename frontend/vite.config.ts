import { defineConfig } from "vitest/config";
import react from "@vitejs/plugin-react";

// `npm run dev` proxies the API and the 3D viewer (with its websocket) to a local `handbench serve`.
const backend = process.env.HANDBENCH_BACKEND ?? "http://127.0.0.1:8000";

export default defineConfig({
  plugins: [react()],
  build: {
    outDir: "dist",
    chunkSizeWarningLimit: 6000,
    // plotly (its cartesian bundle, ≈ 1.5 MB) in a chunk of its own: its hashed name stays the same across app changes,
    // so a browser keeps it cached while the app's code (≈ 0.2 MB) is fetched anew
    rollupOptions: { output: { manualChunks: (id: string) => (id.includes("node_modules/plotly.js") ? "plotly" : undefined) } },
  },
  server: {
    proxy: {
      "/api": backend,
      "/viewer": { target: backend, ws: true },
    },
  },
  test: { include: ["src/**/*.test.ts"], environment: "node" },
});
