/**
 * The 3D view of the knee at a chosen flexion: the implant components as meshes, the
 * fitted contact spheres (thesis Fig. 5.3) as outlines, each ligament strand as a line coloured by
 * its tension, for the original or the optimised placement. The scene is a job artifact
 * (`knee-scene.json`, engine/knee/scene.py: tibia frame, millimetres); it is large, so it
 * is fetched only when the panel is first opened. A slider chooses the frame by knee flexion.
 */
import type { PlotlyStatic } from "plotly.js-dist-min";

import { api, unwrap } from "../api/client";
import { ApiProblem, describeError } from "../api/errors";
import type { KneeScene, PlanKneeResult, SceneFrame, ScenePose } from "../api/types";
import { h, replaceChildren } from "../dom";
import { errorNotice, loadingNotice } from "../ui";
import { PLOT_CONFIG, whenAttached } from "./plotly";

/** Three numbers (x, y, z): the generated type says an array, the spec says of length 3. */
type Vec3 = number[];
type Component = keyof KneeScene["meshes"];


const COMPONENTS: { name: Component; colour: string }[] = [
  { name: "femoral", colour: "#a7a9b4" },
  { name: "tibial", colour: "#e3d3a4" },
  { name: "patellar", colour: "#8fb3c9" },
];
const SPHERE_WORDS: Record<string, string> = {
  MFC: "medial femoral condyle",
  LFC: "lateral femoral condyle",
  MTG: "medial trochlear facet",
  LTG: "lateral trochlear facet",
  MTP: "medial tibial plateau",
  LTP: "lateral tibial plateau",
  P: "patellar button",
};
/** Each bundle (thesis Table 5.1; DM's strands grouped as engine/knee/ligaments.py says) in words. */
const BUNDLE_WORDS: Record<string, string> = {
  aMCL: "superficial medial collateral ligament, anterior fibres",
  iMCL: "superficial medial collateral ligament, posterior fibres",
  pMCL: "posterior oblique fibres of the medial collateral ligament",
  CAPm: "deep medial collateral ligament",
  aLCL: "lateral collateral ligament, anterior fibres",
  pLCL: "lateral collateral ligament, posterior fibres",
  aPCL: "posterior cruciate ligament, anterolateral bundle",
  pPCL: "posterior cruciate ligament, posteromedial bundle",
  CAPl: "popliteofibular ligament (lateral capsule)",
  CAPa: "posterior capsule, lateral part",
  CAPo: "posterior capsule, medial and oblique part",
  pMPFL: "medial patellofemoral ligament, proximal third",
  mMPFL: "medial patellofemoral ligament, middle third",
  dMPFL: "medial patellofemoral ligament, distal third",
  pLPFL: "lateral patellofemoral ligament, proximal third",
  mLPFL: "lateral patellofemoral ligament, middle third",
  dLPFL: "lateral patellofemoral ligament, distal third",
  lPL: "patellar tendon, lateral third",
  iPL: "patellar tendon, middle third",
  mPL: "patellar tendon, medial third",
  ITB: "iliotibial band",
};
/** Sequential, lightness-ordered (readable without telling hues apart): low tension light, high dark. */
const TENSION_SCALE: [number, string][] = [
  [0, "#fde0c5"],
  [0.25, "#f9a66c"],
  [0.5, "#e8590c"],
  [0.75, "#a63603"],
  [1, "#4a1500"],
];

function posed(vertices: Vec3[], pose: ScenePose | null): Vec3[] {
  if (!pose) return vertices;
  const [r, t] = [pose.rotation, pose.translation_mm];
  return vertices.map(([x, y, z]) => [
    r[0][0] * x + r[0][1] * y + r[0][2] * z + t[0],
    r[1][0] * x + r[1][1] * y + r[1][2] * z + t[1],
    r[2][0] * x + r[2][1] * y + r[2][2] * z + t[2],
  ]);
}

function poseOf(frame: SceneFrame, body: string): ScenePose | null {
  if (body === "femur_r") return frame.poses.femur_r;
  if (body === "patella_r") return frame.poses.patella_r;
  return null; // the tibia is fixed: the scene's frame
}

/** Three great circles per sphere (sagittal, frontal, transverse), one line trace for all. */
function sphereOutlines(scene: KneeScene, frame: SceneFrame): Record<string, unknown> {
  const x: (number | null)[] = [];
  const y: (number | null)[] = [];
  const z: (number | null)[] = [];
  const text: string[] = [];
  const n = 36;
  for (const [name, sphere] of Object.entries(scene.spheres)) {
    const c = frame.sphere_centres_mm[name];
    for (const plane of [0, 1, 2]) {
      for (let i = 0; i <= n; i += 1) {
        const a = (2 * Math.PI * i) / n;
        const [u, v] = [sphere.radius_mm * Math.cos(a), sphere.radius_mm * Math.sin(a)];
        const p: Vec3 = plane === 0 ? [u, v, 0] : plane === 1 ? [0, u, v] : [u, 0, v];
        x.push(c[0] + p[0]);
        y.push(c[1] + p[1]);
        z.push(c[2] + p[2]);
        text.push(`${SPHERE_WORDS[name] ?? name} sphere, radius ${sphere.radius_mm.toFixed(1)} mm`);
      }
      x.push(null);
      y.push(null);
      z.push(null);
      text.push("");
    }
  }
  return {
    type: "scatter3d",
    mode: "lines",
    name: "fitted contact spheres",
    x,
    y,
    z,
    text,
    hoverinfo: "text",
    line: { color: "rgba(60,60,60,0.35)", width: 2 },
  };
}

function ligamentLines(scene: KneeScene, frame: SceneFrame, maxTension: number): Record<string, unknown> {
  const x: (number | null)[] = [];
  const y: (number | null)[] = [];
  const z: (number | null)[] = [];
  const colour: number[] = [];
  const text: string[] = [];
  frame.ligament_origin_mm.forEach((o, i) => {
    const e = frame.ligament_insertion_mm[i];
    const tension = frame.ligament_tension_N[i];
    const bundle = scene.ligaments.bundles[i];
    const label = `${BUNDLE_WORDS[bundle] ?? `ligament ${bundle}`}: ${tension.toFixed(0)} N`;
    x.push(o[0], e[0], null);
    y.push(o[1], e[1], null);
    z.push(o[2], e[2], null);
    colour.push(tension, tension, tension);
    text.push(label, label, "");
  });
  return {
    type: "scatter3d",
    mode: "lines",
    name: "ligament, tension N",
    x,
    y,
    z,
    text,
    hoverinfo: "text",
    line: {
      width: 4,
      color: colour,
      colorscale: TENSION_SCALE,
      cmin: 0,
      cmax: maxTension,
      showscale: true,
      colorbar: { title: { text: "Ligament tension (N)" }, x: 1.02, len: 0.8 },
    },
  };
}

function sceneData(scene: KneeScene, frame: SceneFrame, maxTension: number): Record<string, unknown>[] {
  const meshes = COMPONENTS.map(({ name, colour }) => {
    const mesh = scene.meshes[name];
    const v = posed(mesh.vertices_mm, poseOf(frame, mesh.body));
    return {
      type: "mesh3d",
      name: mesh.label,
      showlegend: true,
      x: v.map((p) => p[0]),
      y: v.map((p) => p[1]),
      z: v.map((p) => p[2]),
      i: mesh.faces.map((f) => f[0]),
      j: mesh.faces.map((f) => f[1]),
      k: mesh.faces.map((f) => f[2]),
      color: colour,
      flatshading: false,
      lighting: { ambient: 0.45, diffuse: 0.7, specular: 0.15 },
      hoverinfo: "name",
    };
  });
  return [...meshes, sphereOutlines(scene, frame), ligamentLines(scene, frame, maxTension)];
}

/** A left knee is the right-knee model's mirror image: z (the right knee's lateral) changes sign, and
 * each triangle's vertex order is swapped so that its outward normal stays outward. */
function mirrored(traces: Record<string, unknown>[]): Record<string, unknown>[] {
  return traces.map((trace) => {
    const z = (trace.z as (number | null)[]).map((v) => (v === null ? null : -v));
    return trace.type === "mesh3d" ? { ...trace, z, j: trace.k, k: trace.j } : { ...trace, z };
  });
}

/** One cube that holds every frame's meshes (so the view does not jump and keeps equal scales). */
function cubeRanges(scene: KneeScene): [number, number][] {
  const low: Vec3 = [Infinity, Infinity, Infinity];
  const high: Vec3 = [-Infinity, -Infinity, -Infinity];
  for (const frame of scene.frames) {
    for (const { name } of COMPONENTS) {
      const mesh = scene.meshes[name];
      for (const p of posed(mesh.vertices_mm, poseOf(frame, mesh.body))) {
        for (let a = 0; a < 3; a += 1) {
          low[a] = Math.min(low[a], p[a]);
          high[a] = Math.max(high[a], p[a]);
        }
      }
    }
  }
  const half = Math.max(...[0, 1, 2].map((a) => high[a] - low[a])) / 2 + 10;
  return [0, 1, 2].map((a) => [(low[a] + high[a]) / 2 - half, (low[a] + high[a]) / 2 + half]);
}

function sceneView(
  Plotly: PlotlyStatic,
  scene: KneeScene,
  side: "left" | "right",
  signal: AbortSignal,
): HTMLElement {
  if (scene.frames.length === 0) {
    return h("p", { class: "notice warning", role: "note" }, "⚠ No knee solve converged: nothing to show.");
  }
  // the slider runs from the least to the most flexed frame
  const order = scene.frames
    .map((_, i) => i)
    .sort((a, b) => {
      return scene.frames[a].knee_flexion_deg - scene.frames[b].knee_flexion_deg;
    });
  const maxTension = Math.max(1, ...scene.frames.flatMap((f) => f.ligament_tension_N));
  const left = side === "left";
  const [xr, yr, zRight] = cubeRanges(scene);
  const zr = left ? [-zRight[1], -zRight[0]] : zRight;
  const layout = {
    margin: { t: 30, r: 10, l: 10, b: 10 },
    height: 620,
    uirevision: "knee-scene", // keep the user's camera when the frame changes
    legend: { x: 0, y: 1 },
    scene: {
      xaxis: { title: { text: "Anterior (mm)" }, range: xr },
      yaxis: { title: { text: "Superior (mm)" }, range: yr },
      zaxis: { title: { text: left ? "Medial (mm)" : "Lateral (mm)" }, range: zr },
      aspectmode: "cube",
      camera: { up: { x: 0, y: 1, z: 0 }, eye: { x: 1.5, y: 0.5, z: 1.3 } },
    },
  };
  const element = h("div", { class: "plot", "data-testid": "knee-scene-plot" });
  const slider = h("input", {
    type: "range",
    min: "0",
    max: String(order.length - 1),
    step: "1",
    value: "0",
    id: "knee-scene-slider",
    "data-testid": "knee-scene-slider",
  });
  const reading = h("output", { for: "knee-scene-slider", "data-testid": "knee-scene-flexion" });
  const show = (position: number): void => {
    const frame = scene.frames[order[position]];
    const text = `${frame.knee_flexion_deg.toFixed(1)}° (at ${frame.time_s.toFixed(2)} s of the sit-to-stand)`;
    reading.textContent = text;
    slider.setAttribute("aria-valuetext", `${frame.knee_flexion_deg.toFixed(1)} degrees`);
    element.dataset.frame = String(frame.frame);
    void Plotly.react(
      element,
      left ? mirrored(sceneData(scene, frame, maxTension)) : sceneData(scene, frame, maxTension),
      layout,
      PLOT_CONFIG,
    );
  };
  slider.addEventListener("input", () => show(Number(slider.value)));
  whenAttached(element, () => show(Number(slider.value)), signal);
  return h(
    "div",
    {},
    h(
      "div",
      { class: "field knee-scene-slider" },
      h("label", { for: "knee-scene-slider" }, "Knee flexion (°)"),
      slider,
      reading,
    ),
    element,
    h(
      "p",
      { class: "muted" },
      "Seen in the shin bone's frame (fixed): the thigh bone and kneecap move with the knee. Axes in " +
        (left
          ? "millimetres: anterior, superior and towards the patient's right (medial for this left knee); the " +
            "model is a right knee, shown mirrored. "
          : "millimetres: anterior, superior and lateral (a right knee). ") +
        "Each line is one ligament fibre " +
        "from its attachment on one bone to the other, darker when it pulls harder; slack fibres are lightest.",
    ),
  );
}

/** The panel: closed at first; opening it fetches the chosen placement's scene (once per placement). */
export function kneeScenePanel(Plotly: PlotlyStatic, knee: PlanKneeResult, signal: AbortSignal): HTMLElement {
  const sources = [
    { job: knee.placement_job_id, label: "optimised placement" },
    { job: knee.evaluation_job_id, label: "original placement" },
  ];
  const cache = new Map<string, Promise<KneeScene>>();
  const body = h("div", { class: "knee-scene-body" });
  const choice = h(
    "select",
    { id: "knee-scene-placement", "data-testid": "knee-scene-placement" },
    sources.map((s) => h("option", { value: s.job }, s.label)),
  );
  const load = async (): Promise<void> => {
    const job = choice.value;
    replaceChildren(body, loadingNotice("Loading the 3D view…"));
    let pending = cache.get(job);
    if (!pending) {
      pending = unwrap(
        api.GET("/api/v1/jobs/{job_id}/artifacts/knee-scene.json", { params: { path: { job_id: job } }, signal }),
      );
      pending.catch(() => cache.delete(job)); // a failed download may work next time
      cache.set(job, pending);
    }
    try {
      const scene = await pending;
      if (signal.aborted || choice.value !== job) return;
      replaceChildren(body, sceneView(Plotly, scene, knee.side, signal));
    } catch (error) {
      if (signal.aborted) return;
      const reason =
        error instanceof ApiProblem && error.status === 404
          ? "This plan was calculated before the 3D view existed; plan again to see it."
          : describeError(error);
      replaceChildren(body, errorNotice(`The 3D view could not be loaded. ${reason}`));
    }
  };
  const panel = h(
    "details",
    { class: "knee-scene", "data-testid": "knee-scene" },
    h("summary", {}, "3D view of the knee at a chosen flexion"),
    h("div", { class: "field" }, h("label", { for: "knee-scene-placement" }, "Placement shown"), choice),
    body,
  );
  panel.addEventListener("toggle", () => {
    if (panel.open && body.childElementCount === 0) void load();
  });
  choice.addEventListener("change", () => void load());
  return panel;
}
