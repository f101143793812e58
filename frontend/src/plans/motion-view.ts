/**
 * One predicted motion: a stick-figure animation (play / pause / scrub, from the engine's joint
 * positions `stick_figure.points_m`, sagittal plane, x forward and y up, metres) next to its
 * joint-angle plots, with the limiting instants of the cup optima for this activity marked on both.
 */
import type { Data, Layout, PlotlyStatic } from "plotly.js-dist-min";

import { h, uniqueId } from "../dom";
import { PLOT_CONFIG, whenAttached } from "./plotly";
import type { OptimaRow, PredictedMotion } from "../api/types";

export interface MarkedInstant {
  label: string;
  time_s: number;
}

const SVG = "http://www.w3.org/2000/svg";
const JOINT_COLOURS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9"];
const DASHES = ["solid", "dash", "dot", "dashdot", "longdash", "longdashdot"];

/** The limiting instants of this activity in the optima table (one per criterion and index). */
export function limitingInstants(activity: string, rows: OptimaRow[]): MarkedInstant[] {
  const seen = new Map<string, MarkedInstant>();
  for (const row of rows) {
    for (const index of ["aid", "aed"] as const) {
      const frame = row.limiting_frames?.[index];
      if (!row.feasible || !frame || frame.activity !== activity) continue;
      const key = `${index}:${frame.time_s.toFixed(4)}`;
      const label = `criterion ${row.criterion} ${index.toUpperCase()}`;
      const known = seen.get(key);
      // the per-activity and the combined row of a criterion often share the instant: name it once
      const labels = known ? known.label.split(", ") : [];
      if (!labels.includes(label)) labels.push(label);
      seen.set(key, { label: labels.join(", "), time_s: frame.time_s });
    }
  }
  return [...seen.values()].sort((a, b) => a.time_s - b.time_s);
}

function svgElement<K extends keyof SVGElementTagNameMap>(
  tag: K,
  attributes: Record<string, string | number>,
): SVGElementTagNameMap[K] {
  const element = document.createElementNS(SVG, tag);
  for (const [name, value] of Object.entries(attributes)) element.setAttribute(name, String(value));
  return element;
}

function nearestFrame(times: number[], t: number): number {
  let best = 0;
  for (let k = 1; k < times.length; k += 1) if (Math.abs(times[k] - t) < Math.abs(times[best] - t)) best = k;
  return best;
}

/** Where an instant lies: inside the movement (""), at the movement's last frame (the body standing
 * still), or after it (quiet standing, in results stored before the series ended with the movement). */
export function instantPhase(times: number[], t: number, movementEndS: number | null | undefined): string {
  if (movementEndS == null) return "";
  if (t > movementEndS + 1e-6) return " · quiet standing after the movement";
  if (times.length > 1 && nearestFrame(times, t) === times.length - 1)
    return " · end of the movement, standing";
  return "";
}

type StickFigure = NonNullable<PredictedMotion["stick_figure"]>;

/** The joint-angle plot and what moving its time cursor needs. */
interface AnglePlot {
  element: HTMLElement;
  /** The limiting instants' lines, drawn under the cursor. */
  instantShapes: Layout[];
  plotted: boolean;
}

/** The stick figure's drawing: the joints' positions per frame and the SVG parts a frame moves. */
interface FigureDrawing {
  figure: StickFigure;
  points: number[][][];
  svg: SVGSVGElement;
  body: SVGPolylineElement;
  heel: SVGLineElement;
  dots: SVGCircleElement[];
  head: SVGCircleElement;
}

/** The animation's state: the frame shown, the play timer, and what a frame updates. */
interface Player {
  Plotly: PlotlyStatic;
  times: number[];
  instants: MarkedInstant[];
  signal: AbortSignal;
  drawing: FigureDrawing;
  plot: AnglePlot;
  sliderId: string;
  slider: HTMLInputElement;
  timeLabel: HTMLOutputElement;
  play: HTMLButtonElement;
  frame: number;
  timer: number | null;
}

export function motionView(
  Plotly: PlotlyStatic,
  name: string,
  motion: PredictedMotion,
  instants: MarkedInstant[],
  signal: AbortSignal,
): HTMLElement {
  const times = motion.series.time_s;
  const figure = motion.stick_figure;
  const status = motionSummary(name, motion);
  const [limitation, comparison] = motionNotes(motion);
  const plot = anglePlot(Plotly, name, motion, instants, signal);

  if (!figure || times.length === 0) {
    return h(
      "article",
      { class: "motion-view" },
      h("h3", {}, name),
      status,
      limitation,
      comparison,
      h("p", {}, "No joint positions were stored for this motion."),
      plot.element,
    );
  }

  const player = createPlayer(Plotly, times, instants, signal, stickFigure(name, figure), plot);
  wirePlayer(player);
  drawFrame(player, 0, false);
  const jumps = jumpButtons(player, motion);

  return h(
    "article",
    { class: "motion-view", "data-motion": name },
    h("h3", {}, name),
    status,
    limitation,
    comparison,
    h(
      "div",
      { class: "motion-grid" },
      h(
        "div",
        { class: "stick-panel" },
        player.drawing.svg,
        h(
          "div",
          { class: "player" },
          player.play,
          h("label", { for: player.sliderId, class: "visually-hidden" }, `Frame of ${name}`),
          player.slider,
          player.timeLabel,
        ),
        jumps.length > 0 ? h("div", { class: "instant-jumps" }, jumps) : null,
      ),
      plot.element,
    ),
  );
}

/** The motion in one paragraph: its movement, seat-off, peaks and how long it is shown; or that it did not converge. */
function motionSummary(name: string, motion: PredictedMotion): HTMLElement {
  const times = motion.series.time_s;
  const seriesEnd = times.length > 0 ? times[times.length - 1] : 0;
  const hipLoadAbove = motion.hip_load_check.above_measured;
  return h(
    "p",
    { class: motion.converged === false ? "notice error" : "muted", "data-testid": "motion-summary" },
    motion.converged === false
      ? `⚠ The prediction of ${name} did not converge (${motion.ipopt_status}); treat this motion with caution.`
      : [
          `Movement from 0 to ${motion.movement_end_s.toFixed(2)} s (joints at rest from then on)` +
            `; ${motion.activity === "stoop" ? "the body is back upright" : "the body has risen to its final height"} by ${motion.duration_s.toFixed(2)} s. `,
          motion.lift_off_s != null ? `Seat-off at ${motion.lift_off_s.toFixed(2)} s. ` : "",
          `Peak hip flexion ${motion.peak_hip_flexion_deg.toFixed(0)}°. `,
          `Peak hip contact force ${motion.peak_hip_contact_force_bw.toFixed(2)} × body weight` +
            (hipLoadAbove ? " (above the range measured in vivo: see below)." : "."),
          motion.simulated_until_s > seriesEnd + 1e-6
            ? ` Shown until the end of the movement; the simulation then holds quiet standing until ${motion.simulated_until_s.toFixed(1)} s.`
            : "",
        ].join(""),
  );
}

/** The hip load's limitation and the comparison with a measured motion, for a converged prediction. */
function motionNotes(motion: PredictedMotion): [HTMLElement | null, HTMLElement | null] {
  const limitation =
    motion.converged !== false && motion.hip_load_limitation
      ? h(
          "p",
          { class: "notice info", role: "note", "data-testid": "hip-load-limitation" },
          `⚠ ${motion.hip_load_limitation}`,
        )
      : null;
  const comparison =
    motion.converged !== false && motion.motion_comparison
      ? h("p", { class: "muted", "data-testid": "motion-comparison" }, motion.motion_comparison)
      : null;
  return [limitation, comparison];
}

/** The joint angles over time with the limiting instants and a time cursor, plotted once attached. */
function anglePlot(
  Plotly: PlotlyStatic,
  name: string,
  motion: PredictedMotion,
  instants: MarkedInstant[],
  signal: AbortSignal,
): AnglePlot {
  const element = h("div", {
    class: "angle-plot",
    "data-testid": "joint-angle-plot",
    role: "img",
    "aria-label": `Joint angles of ${name}`,
  });
  const plot: AnglePlot = { element, instantShapes: instants.map(instantShape), plotted: false };
  const traces = angleTraces(motion);
  const layout = angleLayout(motion, instants, plot.instantShapes);
  whenAttached(
    element,
    () => void Plotly.newPlot(element, traces, layout, PLOT_CONFIG).then(() => (plot.plotted = true)),
    signal,
  );
  return plot;
}

/** One line per joint angle, told apart by colour and dash. */
function angleTraces(motion: PredictedMotion): Data[] {
  return Object.entries(motion.series.joint_angles_deg).map(([joint, values], k) => ({
    type: "scatter",
    mode: "lines",
    x: motion.series.time_s,
    y: values,
    name: joint,
    line: { color: JOINT_COLOURS[k % JOINT_COLOURS.length], dash: DASHES[k % DASHES.length], width: 2 },
    hovertemplate: `${joint} %{y:.1f}° at %{x:.2f} s<extra></extra>`,
  }));
}

/** A limiting instant's dashed line across the plot. */
function instantShape(m: MarkedInstant): Layout {
  return {
    type: "line",
    xref: "x",
    yref: "paper",
    x0: m.time_s,
    x1: m.time_s,
    y0: 0,
    y1: 1,
    line: { color: "#1a1f24", width: 2, dash: "dash" },
  };
}

/** The time cursor's line at `t`. */
function cursorShape(t: number): Layout {
  return {
    type: "line",
    xref: "x",
    yref: "paper",
    x0: t,
    x1: t,
    y0: 0,
    y1: 1,
    line: { color: "#0072B2", width: 1 },
  };
}

function angleLayout(motion: PredictedMotion, instants: MarkedInstant[], instantShapes: Layout[]): Layout {
  const times = motion.series.time_s;
  const seriesEnd = times.length > 0 ? times[times.length - 1] : 0;
  const instantLabels = instants.map((m, k) => ({
    x: m.time_s,
    y: 1 - 0.08 * k,
    xref: "x",
    yref: "paper",
    text: `limiting: ${m.label}${instantPhase(times, m.time_s, motion.movement_end_s)}`,
    showarrow: false,
    // a label in the later half reads leftwards from its line, so it stays over the movement
    xanchor: m.time_s > seriesEnd / 2 ? "right" : "left",
    font: { size: 10 },
    bgcolor: "rgba(255,255,255,0.85)",
  }));
  return {
    height: 320,
    margin: { l: 52, r: 12, t: 12, b: 44 },
    // the unit on every tick too, not only in the axis title; the axis spans the movement shown (the
    // instants' labels would otherwise stretch it with empty seconds)
    xaxis: {
      title: { text: "Time (s)" },
      ticksuffix: " s",
      ...(times.length > 1 ? { range: [times[0], seriesEnd] } : {}),
    },
    yaxis: { title: { text: "Joint angle (°)" }, ticksuffix: "°" },
    legend: { orientation: "h", y: -0.25, font: { size: 11 } },
    shapes: [...instantShapes, cursorShape(times[0] ?? 0)],
    annotations: instantLabels,
  };
}

/** The stick figure's SVG: ground, foot, and the body, head and joints a frame moves. */
function stickFigure(name: string, figure: StickFigure): FigureDrawing {
  const points = figure.joints.map((joint) => figure.points_m[joint] ?? []);
  const [xMin, xMax, yMin, yMax] = figureBounds(figure, points);
  const svg = svgElement("svg", {
    viewBox: `${xMin} ${-yMax} ${xMax - xMin} ${yMax - yMin}`,
    class: "stick-figure",
    role: "img",
    "aria-label": `Stick figure of ${name}`,
    "data-testid": "stick-figure",
  });
  svg.append(
    svgElement("line", { x1: xMin, x2: xMax, y1: 0, y2: 0, stroke: "#4a5560", "stroke-width": 0.01 }),
  );
  svg.append(
    svgElement("polyline", {
      points: `${figure.heel_x_m ?? 0},0 ${figure.toe_x_m ?? 0},0`,
      stroke: "#1a1f24",
      "stroke-width": 0.025,
      fill: "none",
    }),
  );
  const body = svgElement("polyline", {
    stroke: "#0072B2",
    "stroke-width": 0.03,
    "stroke-linejoin": "round",
    "stroke-linecap": "round",
    fill: "none",
  });
  const heel = svgElement("line", { stroke: "#1a1f24", "stroke-width": 0.02 });
  const dots = figure.joints.map(() => svgElement("circle", { r: 0.022, fill: "#D55E00" }));
  const head = svgElement("circle", { r: 0.09, fill: "#ffffff", stroke: "#0072B2", "stroke-width": 0.025 });
  svg.append(heel, body, head, ...dots);
  return { figure, points, svg, body, heel, dots, head };
}

/** A fixed view box over all frames (x min, x max, y min, y max, m), so the figure moves within a still frame. */
function figureBounds(figure: StickFigure, points: number[][][]): [number, number, number, number] {
  const xs = points
    .flat()
    .map((p) => p[0])
    .concat([figure.heel_x_m ?? 0, figure.toe_x_m ?? 0]);
  const ys = points
    .flat()
    .map((p) => p[1])
    .concat([0]);
  const pad = 0.15;
  return [Math.min(...xs) - pad, Math.max(...xs) + pad, Math.min(...ys) - 0.05, Math.max(...ys) + 0.3];
}

/** The player's controls (play button, frame slider, time reading) at frame 0, not playing. */
function createPlayer(
  Plotly: PlotlyStatic,
  times: number[],
  instants: MarkedInstant[],
  signal: AbortSignal,
  drawing: FigureDrawing,
  plot: AnglePlot,
): Player {
  const sliderId = uniqueId("frame");
  const slider = h("input", {
    id: sliderId,
    type: "range",
    min: 0,
    max: times.length - 1,
    step: 1,
    value: 0,
    "data-testid": "frame-slider",
  });
  const timeLabel = h("output", { for: sliderId, class: "frame-time" });
  const play = h("button", { type: "button", class: "button secondary", "aria-pressed": "false" }, "▶ Play");
  return {
    Plotly,
    times,
    instants,
    signal,
    drawing,
    plot,
    sliderId,
    slider,
    timeLabel,
    play,
    frame: 0,
    timer: null,
  };
}

/** Play / pause, the slider, and the timer's end when the page is left. */
function wirePlayer(player: Player): void {
  player.play.addEventListener("click", () =>
    player.timer === null ? startPlaying(player) : stopPlaying(player),
  );
  player.slider.addEventListener("input", () => {
    if (player.timer !== null) stopPlaying(player);
    drawFrame(player, Number(player.slider.value), true);
  });
  player.signal.addEventListener("abort", () => player.timer !== null && window.clearInterval(player.timer), {
    once: true,
  });
}

/** One button per limiting instant, showing the frame nearest it. */
function jumpButtons(player: Player, motion: PredictedMotion): HTMLButtonElement[] {
  const { times } = player;
  return player.instants.map((m) =>
    h(
      "button",
      {
        type: "button",
        class: "button secondary",
        onclick: () => {
          if (player.timer !== null) stopPlaying(player);
          drawFrame(player, nearestFrame(times, m.time_s), true);
        },
      },
      `Go to limiting instant ${m.label} (${m.time_s.toFixed(2)} s${instantPhase(times, m.time_s, motion.movement_end_s)})`,
    ),
  );
}

/** Show frame `k`: the figure, the slider, the time reading and (`updatePlot`) the plot's cursor. */
function drawFrame(player: Player, k: number, updatePlot: boolean): void {
  const { times, plot } = player;
  player.frame = k;
  poseFigure(player.drawing, k);
  player.slider.value = String(k);
  const near = player.instants.find((m) => nearestFrame(times, m.time_s) === k);
  player.timeLabel.textContent = `t = ${times[k].toFixed(2)} s${near ? ` · limiting instant (${near.label})` : ""}`;
  if (updatePlot && plot.plotted && !player.signal.aborted)
    void player.Plotly.relayout(plot.element, { shapes: [...plot.instantShapes, cursorShape(times[k])] });
}

/** Move the figure's body, joints, head and heel to frame `k`. */
function poseFigure(drawing: FigureDrawing, k: number): void {
  const { figure, body, dots, head, heel } = drawing;
  const at = drawing.points.map((series) => series[k] ?? series[series.length - 1]);
  body.setAttribute("points", at.map(([x, y]) => `${x},${-y}`).join(" "));
  at.forEach(([x, y], j) => {
    dots[j].setAttribute("cx", String(x));
    dots[j].setAttribute("cy", String(-y));
  });
  // The head sits on the trunk line, one head radius and a neck beyond the shoulder.
  const [lumbar, shoulder] = [at[figure.joints.indexOf("lumbar")], at[figure.joints.indexOf("shoulder")]];
  if (lumbar && shoulder) {
    const [dx, dy] = [shoulder[0] - lumbar[0], shoulder[1] - lumbar[1]];
    const length = Math.hypot(dx, dy) || 1;
    head.setAttribute("cx", String(shoulder[0] + (dx / length) * 0.13));
    head.setAttribute("cy", String(-(shoulder[1] + (dy / length) * 0.13)));
  }
  const ankle = at[figure.joints.indexOf("ankle")];
  if (ankle) {
    heel.setAttribute("x1", String(ankle[0]));
    heel.setAttribute("y1", String(-ankle[1]));
    heel.setAttribute("x2", String(figure.heel_x_m ?? ankle[0]));
    heel.setAttribute("y2", "0");
  }
}

function stopPlaying(player: Player): void {
  if (player.timer !== null) window.clearInterval(player.timer);
  player.timer = null;
  player.play.textContent = "▶ Play";
  player.play.setAttribute("aria-pressed", "false");
  drawFrame(player, player.frame, true);
}

/** Play from the frame shown (from the start when at the end), at the series' own pace (≥ 16 ms a frame). */
function startPlaying(player: Player): void {
  const { times } = player;
  if (player.frame >= times.length - 1) player.frame = 0;
  const stepMs = Math.max(16, ((times[times.length - 1] - times[0]) / Math.max(1, times.length - 1)) * 1000);
  player.timer = window.setInterval(() => {
    if (player.signal.aborted || player.frame >= times.length - 1) {
      stopPlaying(player);
      return;
    }
    drawFrame(player, player.frame + 1, false);
  }, stepMs);
  player.play.textContent = "❚❚ Pause";
  player.play.setAttribute("aria-pressed", "true");
}
