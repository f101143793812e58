"""What a surgeon reads on a finished plan: one recommendation first, the feasible region and the
robust safe zone on the maps, the same marker per criterion on screen and in the PDF (one legend,
no label over a marker), the "at the search limit" flag, and tables that never overflow."""

from __future__ import annotations

import base64
import re
import zlib
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.demo import ARTIFACTS_DIR, DEMO_PATIENT_MRN
from tests.browser.test_planning import api_client, finished_plan, wait_for_plan  # noqa: F401 (fixture)
from tests.browser.test_ui import cut_off_options, signed_in
from tests.integration.test_cup_optimisation_job import sit_to_stand_csv
from engine.hip.plots import CRITERION_MARKERS

pytestmark = pytest.mark.browser

#: matplotlib's marker codes (the PDF's maps) as Plotly symbols (the page's maps)
MATPLOTLIB_TO_PLOTLY = {"^": "triangle-up", "o": "circle", "s": "square", "*": "star"}
#: the PDF's words for the markers (its fonts have no ▲ ● ■)
MARKER_WORDS = {"^": "triangle", "o": "circle", "s": "square"}


def pdf_text(pdf: bytes) -> str:
    """The text shown by a ReportLab PDF: the string operands of its content streams (ASCII85 +
    Flate, as ReportLab writes them), lines joined by spaces."""
    chunks = []
    for stream in re.findall(rb"stream\r?\n(.*?)endstream", pdf, re.S):
        data = stream.strip()
        try:
            data = zlib.decompress(base64.a85decode(data.removesuffix(b"~>"), adobe=False))
        except Exception:  # noqa: BLE001 - an image, a font or an uncompressed stream
            continue
        chunks += [m.decode("latin-1") for m in re.findall(rb"\((.*?)(?<!\\)\)\s*Tj", data, re.S)]
    text = " ".join(chunks).replace("\\(", "(").replace("\\)", ")")
    return re.sub(r"\s+", " ", text)


@pytest.fixture(scope="module")
def edge_plan(live_server) -> tuple[str, dict]:
    """A plan of one uploaded sit-to-stand on a grid cut at 40° inclination, recommending by
    criterion 2 (which favours high inclinations): its optimum lies on the grid's edge."""
    with api_client(live_server.base_url) as client:
        patients = client.get("/api/v1/patients", params={"q": DEMO_PATIENT_MRN}).json()["data"]
        demo = next(p for p in patients if p["external_id"] == DEMO_PATIENT_MRN)
        upload = client.post("/api/v1/uploads", files={"file": ("sts.csv", sit_to_stand_csv(), "text/csv")})
        assert upload.status_code == 201, upload.text
        created = client.post("/api/v1/plans", json={
            "patient_id": demo["id"], "name": "edge of the grid", "criterion": 2, "tilt_offsets_deg": [-5, 0, 5],
            "grid": {"anteversion_min_deg": 0, "anteversion_max_deg": 40, "inclination_min_deg": 20,
                     "inclination_max_deg": 40, "step_deg": 1},
            "activities": [{"type": "uploaded", "name": "sit-to-stand", "frames_upload_id": upload.json()["id"]}],
        })
        assert created.status_code == 202, created.text
        plan = wait_for_plan(client, created.json()["id"])
        assert plan["status"] == "succeeded", plan
        result = client.get(f"/api/v1/plans/{plan['id']}/result").json()
        pdf = client.get(f"/api/v1/plans/{plan['id']}/report.pdf")
        assert pdf.status_code == 200
        return plan["id"], result | {"_pdf": pdf.content, "_filename": pdf.headers["content-disposition"]}


def test_the_recommendation_comes_first_with_margins_limit_and_alternatives(
    page: Page, base_url: str, finished_plan: tuple[str, dict], page_errors: list[str]
) -> None:
    plan_id, result = finished_plan
    rec, cup = result["recommendation"], result["cup"]["combined"]
    assert rec["criterion"] == 1 and rec["optimum"] == cup["optima"]["1"]  # the default criterion
    signed_in(page, base_url)
    page.goto(f"{base_url}/plans/{plan_id}")
    card = page.get_by_test_id("recommendation")
    expect(card).to_be_visible()
    optimum = rec["optimum"]
    expect(card.get_by_test_id("recommended-anteversion")).to_have_text(f"Anteversion {optimum['anteversion_deg']:.1f}°")
    expect(card.get_by_test_id("recommended-inclination")).to_have_text(f"inclination {optimum['inclination_deg']:.1f}°")
    expect(card).to_contain_text(f"over θ AID {cup['thresholds']['aid_deg']:g}°")
    limiting = rec["limiting"]
    expect(card).to_contain_text(f"during {limiting['activity']} at {limiting['time_s']:.2f} s")
    expect(card).to_contain_text("inside the Lewinnek zone" if optimum["in_lewinnek_zone"] else
                                 f"{optimum['lewinnek_distance_deg']:.1f}° outside the Lewinnek zone")
    expect(card.get_by_test_id("alternatives").locator("li")).to_have_count(2)
    robust = cup["robust"]
    assert robust["placement"] == "freehand"  # the default placement error
    if robust["optimum"]:
        expect(card.get_by_test_id("robust-optimum")).to_contain_text(
            f"{robust['optimum']['probability'] * 100:.0f} % probability")
    # first: the card is above the maps and the optima table
    above = page.evaluate("""() => {
        const top = (s) => document.querySelector(s).getBoundingClientRect().top;
        return top("[data-testid='recommendation']") < top("[data-testid='map-aid']")
            && top("[data-testid='map-aid']") < top("[data-testid='optima-table']"); }""")
    assert above
    # plain words: no formula names as criterion labels, no duplicated limiting-instant labels
    expect(page.get_by_test_id("optima-table")).not_to_contain_text("max min(")
    labels = page.locator(".limiting-marker, [data-limiting-label]").all_text_contents()
    for label in labels:
        parts = [p.strip() for p in label.split(",")]
        assert len(parts) == len(set(parts)), label
    assert page_errors == []


def test_maps_draw_the_feasible_region_the_robust_zone_and_the_pdf_markers(
    page: Page, base_url: str, finished_plan: tuple[str, dict], page_errors: list[str]
) -> None:
    plan_id, result = finished_plan
    cup = result["cup"]["combined"]
    signed_in(page, base_url)
    page.goto(f"{base_url}/plans/{plan_id}")
    for testid in ("map-aid", "map-aed", "map-min"):
        expect(page.get_by_test_id(testid).locator(".main-svg").first).to_be_visible()
        plot = page.evaluate(
            """(id) => { const el = document.querySelector(`[data-testid='${id}']`);
                return { traces: el.data.map((t) => ({ name: t.name, type: t.type, mode: t.mode,
                           symbol: t.marker && t.marker.symbol, x: t.x, y: t.y, z: t.name === 'Feasible region' ? t.z : null,
                           contours: t.contours || null, showlegend: t.showlegend })),
                         annotations: el.layout.annotations || [], showlegend: el.layout.showlegend,
                         colourbar: el.data[0].colorbar.title.text }; }""",
            testid,
        )
        names = [t["name"] for t in plot["traces"]]
        # the feasible region: min(AID − θ AID, AED − θ AED) ≥ 0, as a constraint contour
        feasible = plot["traces"][names.index("Feasible region")]
        assert feasible["contours"]["type"] == "constraint" and feasible["contours"]["operation"] == ">="
        thresholds = cup["thresholds"]
        for i in (0, 25, 50):
            for j in (0, 20, 50):
                aid, aed = cup["min_aid_deg"][i][j], cup["min_aed_deg"][i][j]
                expected = aid - thresholds["aid_deg"] if aed is None else min(
                    aid - thresholds["aid_deg"], aed - thresholds["aed_deg"])
                assert feasible["z"][i][j] == pytest.approx(expected)
        # the robust zone's 90 % and 95 % lines and its star
        if cup["robust"]["optimum"]:
            assert {"Robust 90 %", "Robust 95 %"} <= set(names)
            star = plot["traces"][names.index("Robust to placement error")]
            assert star["symbol"] == MATPLOTLIB_TO_PLOTLY["*"]
        # one symbol per criterion, the PDF's (engine/hip/plots.py), at the stored optimum
        for criterion, code in CRITERION_MARKERS.items():
            marker = plot["traces"][names.index(f"Criterion {criterion}")]
            assert marker["symbol"] == MATPLOTLIB_TO_PLOTLY[code], (testid, criterion)
            stored = cup["optima"][str(criterion)]
            if stored:
                assert [marker["y"][0], marker["x"][0]] == [stored["anteversion_deg"], stored["inclination_deg"]]
        # no label can cover a marker: no annotations, no in-plot legend; the colour bar names the quantity
        assert plot["annotations"] == [] and plot["showlegend"] is False
        assert "(°)" in plot["colourbar"] and plot["colourbar"] != "deg"
    legend = page.get_by_test_id("map-legend")
    for criterion in (1, 2, 3):
        glyph = {"^": "▲", "o": "●", "s": "■"}[CRITERION_MARKERS[criterion]]
        expect(legend.locator(f"[data-legend='criterion-{criterion}']")).to_contain_text(glyph)
    expect(legend.locator("[data-legend='feasible']")).to_be_visible()
    expect(legend.locator("[data-legend='lewinnek']")).to_be_visible()
    assert page_errors == []


def test_the_search_limit_is_flagged_on_the_page_and_in_the_pdf(
    page: Page, base_url: str, edge_plan: tuple[str, dict], page_errors: list[str]
) -> None:
    plan_id, result = edge_plan
    rec = result["recommendation"]
    assert rec["criterion"] == 2 and "inclination_max" in rec["optimum"]["at_search_limit"]
    signed_in(page, base_url)
    page.goto(f"{base_url}/plans/{plan_id}")
    flag = page.get_by_test_id("recommendation").get_by_test_id("search-limit")
    expect(flag).to_contain_text("At the search limit (the highest inclination searched)")
    expect(flag).to_contain_text("Widen the grid")
    row = page.get_by_test_id("optima-table").locator("tr[data-criterion='2']").first
    expect(row.locator("[data-search-limit]")).to_contain_text("at the edge of the grid")
    # the PDF says the same, names the markers as the page draws them, and cites references
    ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS_DIR / "plan-reading-report.pdf").write_bytes(result["_pdf"])  # to look at (pdftoppm)
    text = pdf_text(result["_pdf"])
    assert "Recommended cup orientation" in text
    assert "At the search limit (highest inclination searched)" in text
    for criterion, code in CRITERION_MARKERS.items():
        assert f"{criterion} ({MARKER_WORDS[code]})" in text
    assert "HIP-CONVENTIONS" not in text and "docs/conventions" not in text and "thesis eqs" not in text
    assert "Murray" in text and "Lewinnek et al." in text
    assert text.index("Recommended cup orientation") < text.index("Patient")
    # no patient identifier in the file name
    assert DEMO_PATIENT_MRN not in result["_filename"] and plan_id in result["_filename"]
    assert page_errors == []


@pytest.mark.parametrize(("width", "height"), [(1280, 800), (768, 1024)])
def test_nothing_overflows(page: Page, base_url: str, finished_plan: tuple[str, dict], width: int, height: int) -> None:
    plan_id, _ = finished_plan
    page.set_viewport_size({"width": width, "height": height})
    signed_in(page, base_url)
    page.goto(f"{base_url}/plans/{plan_id}")
    expect(page.get_by_test_id("map-min").locator(".main-svg").first).to_be_visible()
    expect(page.get_by_test_id("tilt-slopes")).to_be_visible()
    problems = page.evaluate(
        """(width) => {
            const bad = [];
            // a table is either inside a scroll region (that scrolls) or fits its parent
            for (const table of document.querySelectorAll("main table")) {
                const region = table.closest(".table-scroll");
                const box = (region || table.parentElement).getBoundingClientRect();
                if (box.right > width + 1) bad.push(`${table.dataset.testid || table.className} box ends at ${box.right}`);
                if (!region && table.scrollWidth > table.parentElement.clientWidth + 1)
                    bad.push(`${table.dataset.testid || table.className} wider than its column`);
                if (region && getComputedStyle(region).overflowX !== "auto" && table.scrollWidth > region.clientWidth + 1)
                    bad.push(`${table.dataset.testid} clipped`);
            }
            for (const el of document.querySelectorAll("main *")) {
                const r = el.getBoundingClientRect();
                if (r.width > 0 && r.right > width + 1 && !el.closest(".table-scroll")) bad.push(`${el.tagName}.${el.className} ends at ${r.right}`);
            }
            if (document.documentElement.scrollWidth > width) bad.push(`page ${document.documentElement.scrollWidth} wide`);
            return bad.slice(0, 10); }""",
        width,
    )
    assert problems == []
    ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS_DIR / f"plan-reading-{width}.png"), full_page=True)
    Path(ARTIFACTS_DIR / f"plan-reading-{width}.html").write_text(page.content())


def test_a_surgeon_on_an_admin_page_and_the_activity_card(page: Page, base_url: str, page_errors: list[str]) -> None:
    signed_in(page, base_url)
    for path in ("/admin/jobs", "/admin/audit"):
        page.goto(f"{base_url}{path}")
        expect(page.get_by_role("heading", name="Administrators only")).to_be_visible()
        expect(page.get_by_test_id("admins-only")).to_contain_text("for administrators")
    # the wizard's predicted card: a numeric seat height only, and none for a stoop
    page.get_by_role("link", name="Patients", exact=True).first.click()
    page.get_by_role("link", name=DEMO_PATIENT_MRN, exact=True).first.click()
    page.get_by_role("link", name="New plan").click()
    page.get_by_role("button", name="Next →").click()
    page.get_by_role("button", name="Next →").click()
    card = page.locator(".activity-card").first
    expect(card.locator("[data-field='chair_height_m']")).to_be_visible()
    expect(card.locator("[data-condition='low-chair'], [data-condition='high-chair']")).to_have_count(0)
    card.locator("select[data-field='activity']").select_option("stoop")
    expect(card.locator("[data-field='chair_height_m']")).to_be_hidden()
    page.get_by_role("button", name="Next →").click()
    expect(page.locator("[data-field='grid.inclination_min_deg']")).to_be_attached()  # widen the grid here
    # on a tablet every choice reads whole: a criterion by its name, what it maximises in the hint under it
    page.set_viewport_size({"width": 768, "height": 1024})
    expect(page.get_by_label("Recommend by")).to_be_visible()
    assert cut_off_options(page) == []
    page.get_by_label("Recommend by").select_option("2")
    expect(page.locator(".field:has(label:text('Recommend by')) .field-hint")).to_contain_text(
        "largest impingement margin")
    assert page_errors == []


def test_a_recorded_motion_says_which_ground_reactions_it_rests_on(
    page: Page, base_url: str, live_server, shared_data, page_errors: list[str]
) -> None:
    """A plan of a recorded walk without force plates: the page's "Recorded motions" names the
    estimated reactions and their validation (``engine.inverse.reactions``), the peak with its
    unit, and a peak above the in vivo range with its source; the PDF's activity row says the same."""
    from tests.integration.test_cup_optimisation_job import WALK

    with api_client(live_server.base_url) as client:
        patients = client.get("/api/v1/patients", params={"q": DEMO_PATIENT_MRN}).json()["data"]
        demo = next(p for p in patients if p["external_id"] == DEMO_PATIENT_MRN)
        motion = client.post("/api/v1/uploads", files={"file": (
            "walk_ik.mot", shared_data(f"{WALK}/subject01_walk1_ik.mot").read_bytes(), "text/plain")})
        assert motion.status_code == 201, motion.text
        created = client.post("/api/v1/plans", json={
            "patient_id": demo["id"], "name": "recorded walk", "tilt_offsets_deg": [0],
            "activities": [{"type": "recorded", "name": "walking", "motion_upload_id": motion.json()["id"]}]})
        assert created.status_code == 202, created.text
        plan = wait_for_plan(client, created.json()["id"])
        assert plan["status"] == "succeeded", plan
        walk = client.get(f"/api/v1/plans/{plan['id']}/result").json()["recorded_motions"]["walking"]
        words = re.sub(r"\s+", " ", pdf_text(client.get(f"/api/v1/plans/{plan['id']}/report.pdf").content))
    signed_in(page, base_url)
    page.goto(f"{base_url}/plans/{plan['id']}")
    view = page.locator("[data-recorded='walking']")
    expect(view).to_be_visible(timeout=30_000)
    expect(view.get_by_test_id("recorded-summary")).to_contain_text(
        f"peak hip contact force {walk['peak_hip_force_bw']:.2f} × body weight at {walk['peak_time_s']:.2f} s")
    expect(view.get_by_test_id("recorded-reactions")).to_have_text(walk["reactions"])
    assert walk["reactions"].startswith("Ground reactions: estimated from the motion")
    limitation = view.get_by_test_id("hip-load-limitation")
    if walk["hip_load_check"]["above_measured"]:
        expect(limitation).to_contain_text("instrumented hip implants")
    else:
        expect(limitation).to_have_count(0)
    assert "Ground reactions: estimated from the motion" in words
    assert f"peak {walk['peak_hip_force_bw']:.2f}" in words
    assert not page_errors
