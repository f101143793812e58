/**
 * One recorded motion's hip forces (inverse dynamics): the peak, whether the muscle forces
 * converged, which ground reactions were measured, and a peak above the in vivo range flagged.
 */
import { h } from "../dom";
import type { RecordedMotion } from "../api/types";

export function recordedView(name: string, motion: RecordedMotion): HTMLElement {
  const summary =
    `Hip forces by inverse dynamics over ${motion.n_frames} frames: peak hip contact force ` +
    `${motion.peak_hip_force_bw.toFixed(2)} × body weight at ${motion.peak_time_s.toFixed(2)} s` +
    (motion.hip_load_check.above_measured ? " (above the range measured in vivo: see below)." : ".");
  return h(
    "section",
    { class: "motion-view", "data-recorded": name },
    h("h3", {}, `Recorded ${name}`),
    h("p", { class: "muted", "data-testid": "recorded-summary" }, summary),
    motion.static_optimisation_converged
      ? null
      : h(
          "p",
          { class: "notice error", "data-testid": "recorded-not-converged" },
          "⚠ The muscle forces did not converge on every frame; treat these hip forces with caution.",
        ),
    h("p", { class: "muted", "data-testid": "recorded-reactions" }, motion.reactions),
    motion.hip_load_limitation
      ? h(
          "p",
          { class: "notice info", role: "note", "data-testid": "hip-load-limitation" },
          `⚠ ${motion.hip_load_limitation}`,
        )
      : null,
  );
}
