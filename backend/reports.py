"""The PDF planning report (ReportLab), for the patient's record: plan, software version and date,
patient; the hip part leads with the recommended cup orientation (the plan's criterion over all
activities, margins, what limits it, distance from the Lewinnek zone, the orientation robust to
placement error, the alternatives), then implant, activities, contour maps, optima table,
pelvic-tilt study and assumptions; the knee part (implant, targets and weights, the recommended
displacement, the index plots, the sensitivity summary, limitations with their validation figures
and sources)."""

from __future__ import annotations

import io
from datetime import UTC, datetime
from xml.sax.saxutils import escape

from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle, getSampleStyleSheet
from reportlab.lib.units import mm
from reportlab.platypus import Image, KeepTogether, PageBreak, Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle

from backend.db.models import Patient, Plan
from backend.jobs.kinds.cup_optimisation import CRITERION_WORDS
from backend.jobs.kinds.knee_placement import INDEX_PLOTS as KNEE_INDEX_PLOTS
from backend.schemas.plans import PlanResult
from backend.version import code_version
from engine.knee.constants import CALIBRATED_LIGAMENT_SETS
from engine.knee.validation_statements import limitations as knee_limitations

# The PDF's standard fonts cover Latin-1 only (° yes; θ, ≥, ▲ no), so the labels spell them out.
#: the marker of each criterion on the maps (engine/hip/plots.py, the same on screen)
MARKER_WORDS = {1: "triangle", 2: "circle", 3: "square"}
CRITERIA = {c: f"{c} ({MARKER_WORDS[c]}): {words}" for c, words in CRITERION_WORDS.items()}
EDGE_WORDS = {"anteversion_min": "lowest anteversion searched", "anteversion_max": "highest anteversion searched",
              "inclination_min": "lowest inclination searched", "inclination_max": "highest inclination searched"}
ASSUMPTIONS = [
    "Angles are radiographic anteversion and inclination (Murray, J Bone Joint Surg Br 1993;75:228-232) in the "
    "pelvic frame recommended by the International Society of Biomechanics (Wu et al., J Biomech 2002;35:543-548); "
    "the Lewinnek zone is anteversion 15 +/- 10 degrees, inclination 40 +/- 10 degrees (Lewinnek et al., J Bone "
    "Joint Surg Am 1978;60:217-220).",
    "AID is the angular distance from impingement of the neck on the cup rim, AED the angular distance of the hip "
    "contact force from the cup rim (edge loading), each the smallest over every instant of every activity; the "
    "three criteria and the thresholds follow Predictive Dynamic Simulation of Human Movement Following Hip and "
    "Knee Replacement (PhD thesis), chapter 3.",
    "Instants whose hip contact force is below 5% of body weight carry no edge-loading risk and are skipped for AED.",
    "The robust orientation assumes independent normal placement errors: freehand SD 8.0 degrees anteversion and "
    "8.4 inclination (Callanan et al., Clin Orthop Relat Res 2011;469:319-329), robotic 3.6 and 3.2 (Kanawade et "
    "al., J Arthroplasty 2015;30:392-397).",
    "Predicted motions come from a sagittal, left-right symmetric model with the feet fixed; "
    "hip adduction and rotation are held constant during them.",
    "A planning aid, not a prescription: the surgeon remains responsible for the implant position.",
]


def _search_limit(optimum) -> str:  # noqa: ANN001
    edges = getattr(optimum, "at_search_limit", None) or []
    return (" At the search limit (" + ", ".join(EDGE_WORDS.get(e, e) for e in edges) +
            "): the best orientation may lie outside the searched grid; widen it.") if edges else ""


def _lewinnek(optimum) -> str:  # noqa: ANN001
    return ("inside the Lewinnek zone" if optimum.in_lewinnek_zone
            else f"{optimum.lewinnek_distance_deg:.1f}° outside the Lewinnek zone")


def limiting_instants(result: PlanResult, activity: str) -> list[str]:
    """'AID at 0.81 s (criteria 1, 2)' for each instant of ``activity`` that limits an optimum."""
    found: dict[tuple[str, float], set[int]] = {}
    for row in result.optima_table:
        for index in ("aid", "aed"):
            frame = getattr(row.limiting_frames, index, None) if row.limiting_frames else None
            if row.feasible and frame is not None and frame.activity == activity:
                found.setdefault((index.upper(), round(frame.time_s, 2)), set()).add(row.criterion)
    return [f"{index} at {time_s:.2f} s (criteri{'on' if len(c) == 1 else 'a'} {', '.join(map(str, sorted(c)))})"
            for (index, time_s), c in sorted(found.items(), key=lambda item: item[0][1])]


def _durations(motion) -> str:  # noqa: ANN001
    """The motion's timing in the page's words (``motion-view.ts``): the movement's end, and when the
    body has risen (a stoop: is back upright)."""
    if motion is None:
        return "duration ?"
    done = "back upright" if motion.activity == "stoop" else "risen"
    return f"movement 0–{motion.movement_end_s:.2f} s ({done} by {motion.duration_s:.2f} s)"


def _index_runs(values, indices: list[int]) -> str:
    """``values[k]`` for ``k`` in ``indices`` (sorted), runs of consecutive ``k`` as one range, in
    degrees: "−20° to −12°, +15° to +20°"; every value: "every tilt studied (…)"."""
    def deg(v: float) -> str:
        return f"{'+' if v > 0 else '−' if v < 0 else ''}{abs(v):g}°"

    if len(indices) == len(values):
        return f"every tilt studied ({deg(values[0])} to {deg(values[-1])})"
    runs: list[list[int]] = []
    for k in indices:
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    return ", ".join(deg(values[r[0]]) if len(r) == 1 else f"{deg(values[r[0]])} to {deg(values[r[-1]])}" for r in runs)


def recommendation_story(result: PlanResult, styles) -> list:  # noqa: ANN001
    """The report's first section: the recommended orientation, then the robust one and the alternatives."""
    h2, body = styles["Heading2"], styles["BodyText"]
    rec, combined = result.recommendation, result.cup.combined
    thresholds = combined.thresholds
    story = [Paragraph("Recommended cup orientation", h2)]
    if rec is None:
        return story + [Paragraph("This plan was computed before recommendations existed: retry its steps.", body)]
    optimum = rec.optimum
    if optimum is None:
        story.append(Paragraph(f"No orientation on the searched grid meets criterion {CRITERIA[rec.criterion]} at "
                               f"thresholds AID {thresholds.aid_deg:g}° and AED {thresholds.aed_deg:g}°.", body))
    else:
        limiting = rec.limiting
        aed_margin = ("no instant loads the hip enough to count" if rec.aed_margin_deg is None
                      else f"{rec.aed_margin_deg:+.1f}° over the threshold {thresholds.aed_deg:g}°")
        story += [
            Paragraph(f"<b>Anteversion {optimum.anteversion_deg:.1f}°, inclination {optimum.inclination_deg:.1f}°</b> "
                      f"(radiographic), {_lewinnek(optimum)}.", styles["Heading3"]),
            Paragraph(f"Criterion {CRITERIA[rec.criterion]}; all activities combined "
                      f"({', '.join(combined.activities)}). Impingement margin AID {optimum.aid_deg:.1f}° "
                      f"({rec.aid_margin_deg:+.1f}° over the threshold {thresholds.aid_deg:g}°); edge-loading margin "
                      f"AED {_fmt(optimum.aed_deg)} ({aed_margin})."
                      + (f" Limited by the {'edge-loading' if rec.limiting_index == 'AED' else 'impingement'} margin "
                         f"during {limiting.activity} at {limiting.time_s:.2f} s." if limiting else "")
                      + _search_limit(optimum), body)]
    if result.cup.mobility_effect is not None:  # how the patient's spinopelvic mobility moved it
        story.append(Paragraph(result.cup.mobility_effect.words, body))
    robust = combined.robust
    if robust is not None and robust.optimum is not None:
        r = robust.optimum
        nominal = robust.nominal_optima_probability.get(str(rec.criterion))
        story.append(Paragraph(
            f"Robust to {robust.placement} placement error (SD {robust.anteversion_sd_deg:g}° anteversion, "
            f"{robust.inclination_sd_deg:g}° inclination; star on the maps): anteversion {r.anteversion_deg:.1f}°, "
            f"inclination {r.inclination_deg:.1f}°, {100 * r.probability:.0f}% probability that the cup as placed "
            f"keeps both margins over their thresholds"
            + (f" (the recommendation above: {100 * nominal:.0f}%)." if nominal is not None else "."), body))
    rows = [["alternative criterion", "anteversion", "inclination", "AID", "AED", "Lewinnek"]]
    for key, alt in rec.alternatives.items():
        label = Paragraph(CRITERIA[int(key)] + (" - at the search limit" if alt and alt.at_search_limit else ""), body)
        rows.append([label, "infeasible", "", "", "", ""] if alt is None else
                    [label, _fmt(alt.anteversion_deg), _fmt(alt.inclination_deg), _fmt(alt.aid_deg), _fmt(alt.aed_deg),
                     "inside" if alt.in_lewinnek_zone else f"{alt.lewinnek_distance_deg:.1f}° out"])
    story += [Spacer(1, 2 * mm), _table(rows, [72 * mm, 23 * mm, 23 * mm, 15 * mm, 15 * mm, 24 * mm])]
    return story


def _table(rows: list[list[str]], widths: list[float]) -> Table:
    table = Table(rows, colWidths=widths, repeatRows=1)
    table.setStyle(TableStyle([
        ("FONT", (0, 0), (-1, 0), "Helvetica-Bold", 9), ("FONT", (0, 1), (-1, -1), "Helvetica", 9),
        ("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#e8e8f0")),
        ("GRID", (0, 0), (-1, -1), 0.3, colors.grey), ("VALIGN", (0, 0), (-1, -1), "MIDDLE"),
    ]))
    return table


def _fmt(value, unit: str = "°") -> str:  # noqa: ANN001
    return "—" if value is None else f"{value:.1f}{unit}"


def status_words(result: PlanResult) -> str:
    """The plan's status in the words of its page and the API (``FINISHED_WORDS``), with the reason a
    plan needs review."""
    from backend.jobs.plans import FINISHED_WORDS

    words = FINISHED_WORDS[result.status]
    return f"{words}: {result.review_reason}" if result.review_reason else words


def plan_report_pdf(plan: Plan, patient: Patient, result: PlanResult, images: dict[str, bytes],
                    generated_by: str) -> bytes:
    styles = getSampleStyleSheet()
    h1, h2, body = styles["Title"], styles["Heading2"], styles["BodyText"]
    cell = ParagraphStyle("cell", parent=body, fontSize=9, leading=11)
    story = [Paragraph("ArthroPlan — pre-operative planning report", h1),
             Paragraph(f"Plan: {plan.name} · created {plan.created_at:%Y-%m-%d %H:%M} UTC · "
                       f"report generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by {generated_by}", body),
             Paragraph(f"Software: ArthroPlan {code_version()}", body),
             Paragraph(f"<b>Status: {status_words(result)}</b>", body),
             *(recommendation_story(result, styles) if result.cup is not None else []),
             Paragraph("Patient", h2),
             # the MRN (up to 64 characters) and the conditions wrap inside their cells
             _table([["MRN", "sex", "born", "height", "mass", "side", "tilt stand/sit", "conditions"],
                     [Paragraph(escape(patient.external_id), cell), patient.sex, str(patient.birth_year),
                      f"{patient.height_m:.2f} m", f"{patient.mass_kg:.0f} kg", patient.operated_side,
                      f"{patient.standing_pelvic_tilt_deg:.0f}° / {patient.sitting_pelvic_tilt_deg:.0f}°",
                      Paragraph(", ".join(n for n, on in (("lumbar fusion", patient.lumbar_fusion),
                                                          ("hip pain", patient.hip_pain),
                                                          ("knee pain", patient.knee_pain)) if on) or "none", cell)]],
                    [38 * mm, 14 * mm, 12 * mm, 16 * mm, 15 * mm, 12 * mm, 24 * mm, 44 * mm])]
    if result.cup is not None:
        story += _hip_section(plan, result, images, styles)
    if result.knee is not None:  # on a page of its own after a hip part; right after the patient otherwise
        story += knee_section(result.knee, images, styles, new_page=result.cup is not None)
    buffer = io.BytesIO()
    SimpleDocTemplate(buffer, pagesize=A4, title=f"ArthroPlan report {plan.name or plan.id}",
                      author="ArthroPlan", leftMargin=15 * mm, rightMargin=15 * mm).build(story)
    return buffer.getvalue()


def _recorded_details(motion) -> str:  # noqa: ANN001
    """A recorded activity's row: its peak, which ground reactions it rests on, the in vivo check."""
    if motion is None:
        return "recorded motion, hip forces by inverse dynamics"
    details = (f"recorded motion, hip forces by inverse dynamics: peak {motion.peak_hip_force_bw:.2f} × body weight "
               f"at {motion.peak_time_s:.2f} s")
    if not motion.static_optimisation_converged:
        details += "; the muscle forces did NOT converge on every frame"
    for sentence in (motion.reactions, motion.hip_load_limitation):
        if sentence:
            details += ". " + sentence
    return details


def _hip_section(plan: Plan, result: PlanResult, images: dict[str, bytes], styles) -> list:  # noqa: ANN001
    """The hip part after the recommendation: implant, activities, optima, tilt study, maps, assumptions."""
    h2, body = styles["Heading2"], styles["BodyText"]
    spec = plan.specification
    implant = result.cup.combined.implant
    story = [Paragraph("Implant", h2),
             _table([["head", "neck", "cup opening", "neck-shaft", "stem flex.", "stem add.", "antetorsion"],
                     [_fmt(implant.get("head_diameter_mm"), " mm"), _fmt(implant.get("neck_diameter_mm"), " mm"),
                      _fmt(implant.get("cup_opening_deg")), _fmt(implant.get("neck_shaft_angle_deg")),
                      _fmt(implant.get("stem_flexion_deg")), _fmt(implant.get("stem_adduction_deg")),
                      _fmt(implant.get("stem_antetorsion_deg"))]], [25 * mm] * 7),
             Paragraph("Activities", h2)]
    activity_rows = [["activity", "source", "details"]]
    for activity in spec["activities"]:
        name = activity.get("name") or activity.get("activity")
        if activity["type"] == "predicted":
            motion = result.predicted_motions.get(name)
            condition = motion.condition.name if motion else "?"
            details = (f"predicted {activity['activity']}, condition {condition}, "
                       f"{_durations(motion)}, peak hip flexion "
                       f"{_fmt(motion.peak_hip_flexion_deg if motion else None)}, "
                       f"{'the simulation converged' if motion and motion.converged else 'the simulation did NOT converge'}")
            for sentence in (motion.hip_load_limitation, motion.motion_comparison) if motion else ():
                if sentence:
                    details += ". " + sentence
        elif activity["type"] == "recorded":
            details = _recorded_details(result.recorded_motions.get(name))
        else:
            details = "hip angles and forces from an uploaded file (computed outside ArthroPlan)"
        instants = limiting_instants(result, name)
        if instants:
            details += "; limiting instants: " + "; ".join(instants)
        activity_rows.append([name, activity["type"], Paragraph(details, body)])
    story += [_table(activity_rows, [30 * mm, 22 * mm, 123 * mm]),
              Paragraph(f"Thresholds: AID {spec['threshold_aid_deg']:.0f}°, AED {spec['threshold_aed_deg']:.0f}°; "
                        f"pelvic tilt offset {spec['pelvic_tilt_deg']:.0f}°.", body),
              Paragraph("All optima, per activity", h2)]
    rows = [["criterion", "activity", "anteversion", "inclination", "AID", "AED", "Lewinnek"]]
    for row in result.optima_table:
        label = Paragraph(CRITERIA[row.criterion] + (" - at the search limit" if row.at_search_limit else ""), body)
        activity_label = "all activities" if row.activity == "combined" else row.activity
        if row.feasible:
            rows.append([label, activity_label, _fmt(row.anteversion_deg), _fmt(row.inclination_deg), _fmt(row.aid_deg),
                         _fmt(row.aed_deg), "inside" if row.in_lewinnek_zone else "outside"])
        else:
            rows.append([label, activity_label, "infeasible", "", "", "", ""])
    story.append(_table(rows, [56 * mm, 26 * mm, 23 * mm, 23 * mm, 14 * mm, 14 * mm, 20 * mm]))
    mobility = result.cup.spinopelvic
    if mobility is not None:
        story.append(Paragraph(
            f"Spinopelvic mobility (standing minus sitting pelvic tilt): {mobility.mobility_deg:.0f}° "
            f"({mobility.mobility_class}; {mobility.classification_source}).", body))
    sweep = result.cup.tilt_sweep
    if sweep:
        slopes = sweep.slopes["1"]
        story.append(Paragraph(
            f"Pelvic-tilt study (criterion 1): optimal anteversion changes by {_fmt(slopes.anteversion_deg_per_deg, '°/°')} and "
            f"inclination by {_fmt(slopes.inclination_deg_per_deg, '°/°')} per degree of anterior tilt "
            f"(the thesis found +0.72 and +0.19 °/° for its subject).", body))
        limited = [k for k, opt in enumerate(sweep.optima["1"]) if opt is not None and opt.at_search_limit]
        if limited:
            story.append(Paragraph("At the search limit for tilt offsets " + _index_runs(sweep.offsets_deg, limited) +
                                   ": the optimum lies on the edge of the searched grid; widen it.", body))
    for name, caption in (("contours.png", "Impingement (AID) and edge-loading (AED) margins at the worst instant of "
                                           "all activities, and the smaller of the two"),
                          ("tilt-sweep.png", "Optimum versus pelvic tilt")):
        if name in images:
            story += [Spacer(1, 4 * mm), KeepTogether([Paragraph(caption, h2), _image(images[name], 180 * mm)])]
    motions = [(name, images[f"motion:{name}"]) for name in result.predicted_motions if f"motion:{name}" in images]
    if motions:
        story += [Paragraph("Motion of each predicted activity", h2),
                      Paragraph("Hip angles and hip contact force during the movement.", body)]
        story += [_image(png, 180 * mm) for _, png in motions]
    story += [Paragraph("Assumptions", h2)] + [Paragraph("• " + a, body) for a in ASSUMPTIONS]
    return story


# --- the knee part ----------------------------------------------------------------------------
KNEE_DOFS = ("anterior", "superior", "lateral", "abduction", "internal", "flexion")
#: the indices with their units, as the page's tables and axes write them
KNEE_INDICES = (("I_LD", "I_LD (no unit, medial +)"), ("I_LB", "I_LB (no unit, medial tighter +)"),
                ("alpha_VV_deg", "α_VV (°, varus +)"))
#: the ligament sets in words (the engine's names ``jw_calibrated`` / ``dm`` / ``thesis``; a test checks every
#: set has its words)
LIGAMENT_SET_WORDS = {"jw_calibrated": "the Grand Challenge DM knee model's 149 strands, their slack lengths "
                                       "calibrated on the measured knee forces of a knee-replacement patient "
                                       "walking (a calibration on gait, used for a chair rise)",
                      "dm": "the Grand Challenge DM knee model's 149 strands (OpenSim JAM)",
                      "thesis": "the thesis's ligament bundles on the DM knee's bones"}
#: the knee model's limitations, with the validation figures behind them (one source with the page's:
#: engine.knee.validation_statements, each figure checked by the test that measures it)
KNEE_LIMITATIONS = knee_limitations()


def knee_recommendation_paragraphs(recommendation, styles) -> list:  # noqa: ANN001
    """The knee recommendation first (the same as the page's and the API's ``knee.recommendation``):
    the summary, the moves in order of effect with their expected changes, what gets worse, the moves
    too small to set, and the indices defined in words."""
    h3, body = styles["Heading3"], styles["BodyText"]
    story = [Paragraph("Recommendation", h3), Paragraph(recommendation.summary, body)]
    for number, move in enumerate(recommendation.moves, start=1):
        expected = "; ".join(move.expected_words) or "no expected change above the noise of the model"
        story.append(Paragraph(f"{number}. {move.words}: {expected}.", body))
    if recommendation.worse:
        story.append(Paragraph("Gets worse: " + "; ".join(w.words for w in recommendation.worse) + ".", body))
    if recommendation.folded:
        settable = recommendation.settable
        story.append(Paragraph(f"Below what can be set ({settable['mm']:g} mm / {settable['deg']:g}°), not listed "
                               "above: " + "; ".join(m.words for m in recommendation.folded) + ".", body))
    story += [Paragraph(text, body) for text in recommendation.definitions.values()]
    return story


def knee_section(knee, images: dict[str, bytes], styles, new_page: bool = True) -> list:  # noqa: ANN001
    """The knee part: implant, targets and weights, displacement (Table 5.3 layout), band means
    (each band's name over its "before" and "after"), the index plots (Fig. 5.20), the largest
    sensitivities (Fig. 5.19), limitations; symbols and units as on the page."""
    h2, body = styles["Heading2"], styles["BodyText"]
    placement, co = knee.placement, knee.evaluation.co_simulation
    story = [*([PageBreak()] if new_page else []),
             Paragraph(f"Knee replacement (TKA), {knee.side} knee: component placement", h2),
             *knee_recommendation_paragraphs(knee.recommendation, styles),
             Paragraph(f"Implant: {placement.implant}; ligaments: "
                       f"{LIGAMENT_SET_WORDS.get(placement.ligaments, placement.ligaments)}. Activity: predicted "
                       f"sit-to-stand (condition {co.condition}, age {_fmt(co.age_years, ' y')}), knee loads "
                       f"{'settled' if co.status == 'converged' else 'not settled'} after {co.iterations} passes "
                       "of the co-simulation.", body),
             Paragraph(f"Targets: load distribution I_LD {placement.targets.I_LD:g}, ligament balance I_LB "
                       f"{placement.targets.I_LB:g}, varus/valgus α_VV {placement.targets.alpha_VV_deg:g}°. Weights: "
                       f"load distribution {placement.weights.w_LD:g}, ligament balance {placement.weights.w_LB:g}, "
                       f"varus/valgus {placement.weights.w_VV:g} (per degree²). Each move within "
                       f"±{placement.bounds_mm:g} mm, ±{placement.bounds_deg:g}°. Distance from the targets "
                       f"(weighted, lower is closer) {knee.cost_before:.2f} before, {knee.cost_after:.2f} after "
                       f"({placement.iterations} iterations, {placement.evaluations} solves; "
                       f"{'every solve converged' if knee.converged else 'needs review: not every solve converged, see the status on page 1'}).", body),
             *calibration_paragraphs(knee.evaluation.calibration, body, knee.evaluation.ligaments),
             Paragraph("Recommended displacement from the reference placement (+ anterior, "
                       "superior, lateral, abduction raises the medial side; * at its bound)", body)]
    values = {(r.component, r.dof): r for r in knee.recommended_displacement}
    rows = [["component"] + [f"{d} ({'°' if d in ('abduction', 'internal', 'flexion') else 'mm'})"
                             for d in KNEE_DOFS]]
    for component in ("femoral", "tibial"):
        rows.append([component] + [f"{values[(component, d)].value:.2f}{'*' if values[(component, d)].at_bound else ''}"
                                   for d in KNEE_DOFS])
    story.append(_table(rows, [25 * mm] + [26 * mm] * 6))
    band_rows = [["index", "low < 30°", "", "mid 30–60°", "", "high > 60°", ""],
                 ["", "before", "after", "before", "after", "before", "after"]]
    for name, label in KNEE_INDICES:
        row = [label]
        for band in ("low", "mid", "high"):
            for bands in (knee.bands_before, knee.bands_after):
                value = getattr(getattr(bands, band), name)
                row.append("—" if value is None else f"{value:.3f}")
        band_rows.append(row)
    bands_table = _table(band_rows, [48 * mm] + [22 * mm] * 6)
    bands_table.setStyle(TableStyle([  # each band's name over its two columns, the index over both header rows
        ("SPAN", (0, 0), (0, 1)), ("SPAN", (1, 0), (2, 0)), ("SPAN", (3, 0), (4, 0)), ("SPAN", (5, 0), (6, 0)),
        ("ALIGN", (1, 0), (-1, 0), "CENTER"), ("FONT", (0, 1), (-1, 1), "Helvetica-Bold", 9),
        ("BACKGROUND", (0, 1), (-1, 1), colors.HexColor("#e8e8f0"))]))
    story += [Spacer(1, 3 * mm), Paragraph("Flexion-band means before and after", body), bands_table]
    if KNEE_INDEX_PLOTS in images:
        story += [Paragraph("Indices against knee flexion, original and optimised placement", h2),
                  _image(images[KNEE_INDEX_PLOTS], 180 * mm)]
    story += [Paragraph("Sensitivity: the largest band-mean changes for ±1 mm / ±3°", h2),
              _table(_top_effects(knee.sensitivity.effects), [40 * mm, 50 * mm, 30 * mm, 30 * mm, 30 * mm])]
    return story + knee_limitations_paragraphs(styles)


def knee_limitations_paragraphs(styles) -> list:  # noqa: ANN001
    """The knee model's limitations with their validation figures (the page's, from the reference)."""
    return [Paragraph("Knee model: limitations and validation", styles["Heading2"]),
            *(Paragraph("• " + text, styles["BodyText"]) for text in KNEE_LIMITATIONS)]


def calibration_paragraphs(calibration, body, ligaments: str) -> list:
    """What the ligaments were calibrated to (thesis eq. 5.10, not named in the text), the fit, and the
    factors per bundle; without a calibration, whether the set's slack lengths are nominal."""
    if calibration is None:
        if ligaments in CALIBRATED_LIGAMENT_SETS:
            return [Paragraph("Ligaments: slack lengths calibrated on another patient's measured knee forces in "
                              "walking (not on this patient's).", body)]
        return [Paragraph("Ligaments: nominal slack lengths (not calibrated to this patient's measured knee "
                          "forces).", body)]
    c = calibration
    rows = [["ligament bundle", "slack length (× nominal)"]] + [
        [b.name, f"{b.slack_length_factor:.3f}{' (at the ±10 % limit)' if b.at_limit else ''}"]
        for b in c.bundles if abs(b.slack_length_factor - 1) >= 5e-4]
    return [Paragraph(f"Ligaments calibrated to measured knee forces. {c.note} Fit of the medial "
                      f"and lateral forces: RMS {c.rms_before_N:.0f} N ({c.rms_before_bw:.2f} BW) with the nominal "
                      f"slack lengths, {c.rms_after_N:.0f} N ({c.rms_after_bw:.2f} BW) calibrated; cost "
                      f"{c.cost_before:.4g} -> {c.cost_after:.4g} ({c.iterations} of at most {c.max_iterations} "
                      f"iterations, {c.evaluations} knee solves; {c.status}). Bundles changed by 0.05 % or more:",
                      body),
            _table(rows, [110 * mm, 50 * mm]), Spacer(1, 3 * mm)] + (
        [] if c.same_motion else
        [Paragraph(f"Caution: the measured forces are from {c.measured_activity.replace('-', ' ')}, not the "
                   "simulated sit-to-stand.", body)])


def _top_effects(effects, per_index: int = 3) -> list[list[str]]:  # noqa: ANN001
    """Per index, the perturbations whose largest |band mean change| is greatest."""
    rows = [["perturbation", "index", "low < 30°", "mid 30–60°", "high > 60°"]]
    for name, label in KNEE_INDICES:
        key = f"d_{name}"
        by_step: dict[tuple, dict] = {}
        for e in effects:
            by_step.setdefault((e.component, e.dof, e.step), {})[e.band] = getattr(e, key)
        ranked = sorted(by_step.items(), key=lambda item: -max(abs(v) for v in item[1].values() if v is not None)
                        if any(v is not None for v in item[1].values()) else 0)
        for (component, dof, step), bands in ranked[:per_index]:
            unit = "°" if dof in ("abduction", "internal", "flexion") else " mm"
            rows.append([f"{component} {dof} {step:+g}{unit}", label] +
                        ["—" if bands.get(b) is None else f"{bands[b]:+.3f}" for b in ("low", "mid", "high")])
    return rows


def _image(png: bytes, width: float) -> Image:
    image = Image(io.BytesIO(png))
    ratio = image.imageHeight / image.imageWidth
    image.drawWidth, image.drawHeight = width, width * ratio
    return image
