"""Request bodies for tests."""

from __future__ import annotations

import uuid


def patient_body(**overrides) -> dict:
    body = {
        "external_id": f"MRN-{uuid.uuid4().hex[:8]}", "sex": "female", "birth_year": 1955, "height_m": 1.68,
        "mass_kg": 70.0, "operated_side": "right", "standing_pelvic_tilt_deg": 3.0,
        "sitting_pelvic_tilt_deg": -12.0, "lumbar_fusion": False, "hip_pain": True, "knee_pain": False,
        "chair_height_m": 0.45, "notes": "",
    }
    body.update(overrides)
    return body


def pdf_text(pdf: bytes) -> str:
    """The text drawn in a ReportLab PDF: its content streams decoded (ASCII85 + Flate) and joined."""
    return "\n".join(pdf_streams(pdf))


def pdf_streams(pdf: bytes) -> list[str]:
    """A ReportLab PDF's content streams decoded (ASCII85 + Flate), in file order (ReportLab writes one
    per page, in page order), images left out; PDF string escapes of parentheses undone."""
    import base64
    import re
    import zlib

    chunks = []
    for header, data in re.findall(rb"<<(.*?)>>\s*stream\r?\n(.*?)endstream", pdf, re.S):
        if b"/Subtype /Image" in header:
            continue
        if b"ASCII85Decode" in header:
            data = base64.a85decode(data.strip().removeprefix(b"<~").removesuffix(b"~>"))
        if b"FlateDecode" in header:
            try:
                data = zlib.decompress(data)
            except zlib.error:
                continue
        chunks.append(data.decode("latin-1"))
    # text operands are PDF strings: "(Knee \\(TKA\\)) Tj"
    return [c.replace("\\(", "(").replace("\\)", ")").replace("\\\\", "\\") for c in chunks]


def pdf_words(pdf: bytes) -> str:
    """The lines of text a ReportLab PDF draws (its ``(…) Tj`` operands), joined by single spaces, so a
    sentence the layout broke over two lines reads as one; WinAnsi escapes (``\\222``) decoded."""
    import re

    lines = re.findall(r"\((.*?)\) Tj", pdf_text(pdf))
    text = " ".join(re.sub(r"\\(\d{3})", lambda m: bytes([int(m[1], 8)]).decode("cp1252"), line) for line in lines)
    return re.sub(r"\s+", " ", text)



#: L-BFGS-B's message when it met its convergence test
LBFGSB_CONVERGED = "CONVERGENCE: RELATIVE REDUCTION OF F <= FACTR*EPSMCH"


def recosimulated_placement(round_messages: list[str]):
    """An ``optimise_recosimulated`` result that did not converge: settled, every re-co-simulation
    converged, each round's optimiser message as given and none of the rounds ``optimiser_converged``,
    and an index undefined at its optimum (preset 3 re-co-simulated, 2026-12-25)."""
    from types import SimpleNamespace

    from engine.knee.optimise import OptimisationResult
    from engine.knee.placement import Placement

    undefined = SimpleNamespace(solver_converged=True, indices_defined=False)
    rounds = [{"displacement": {}, "optimiser_message": m, "optimiser_converged": False, "cost_fixed_loads": 1.0,
               "cost_recosimulated": 1.0, "co_simulation_status": "converged"} for m in round_messages]
    return OptimisationResult(
        placement=Placement(), cost_before=2.0, cost_after=1.0, before=undefined, after=undefined, converged=False,
        optimiser_message=round_messages[0], iterations=3, evaluations=10, solve_time_s=1.0,
        recosimulation={"settled": True, "tolerance": 0.05, "co_simulation_statuses": ["converged"] * 2,
                        "rounds": rounds})
