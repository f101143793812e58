/**
 * Plotly, loaded only when a plan's results are shown: the library is ~4.7 MB, and the sign-in
 * and patient pages should not wait for it. Vite splits the dynamic import into its own chunk.
 */
import type { PlotlyStatic } from "plotly.js-dist-min";

let loading: Promise<PlotlyStatic> | null = null;

export function loadPlotly(): Promise<PlotlyStatic> {
  loading ??= import("plotly.js-dist-min")
    .then((module) => module.default)
    .catch((error: unknown) => {
      loading = null; // a failed download may succeed on the next attempt
      throw error;
    });
  return loading;
}

/** Plot settings shared by every chart: no Plotly logo, the mode bar only on hover, responsive. */
export const PLOT_CONFIG = { displaylogo: false, responsive: true, displayModeBar: "hover" };

/**
 * A diverging scale centred on 0 (set zmid: 0): PuOr, orange below 0, purple above. It is
 * ordered by lightness as well as hue, so it reads with red–green colour blindness and in greyscale.
 */
export const DIVERGING_SCALE: [number, string][] = [
  [0, "#7f3b08"],
  [0.1, "#b35806"],
  [0.2, "#e08214"],
  [0.3, "#fdb863"],
  [0.4, "#fee0b6"],
  [0.5, "#f7f7f7"],
  [0.6, "#d8daeb"],
  [0.7, "#b2abd2"],
  [0.8, "#8073ac"],
  [0.9, "#542788"],
  [1, "#2d004b"],
];

/** Okabe–Ito colours and distinct symbols for the three criteria's optimum markers. */
export const CRITERION_STYLE: Record<1 | 2 | 3, { colour: string; symbol: string; label: string }> = {
  1: { colour: "#0072B2", symbol: "star", label: "Criterion 1: max min(AID, AED)" },
  2: { colour: "#D55E00", symbol: "diamond", label: "Criterion 2: max AID with AED ≥ θ" },
  3: { colour: "#009E73", symbol: "triangle-up", label: "Criterion 3: max AED with AID ≥ θ" },
};

/**
 * Run `draw` once `element` is in the document: Plotly sizes a responsive chart from its
 * container, which has no width while the page is still being built off-screen.
 */
export function whenAttached(element: HTMLElement, draw: () => void, signal: AbortSignal): void {
  const attempt = (): void => {
    if (signal.aborted) return;
    if (element.isConnected) draw();
    else requestAnimationFrame(attempt);
  };
  attempt();
}
