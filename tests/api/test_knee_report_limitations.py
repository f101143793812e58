"""The knee part of the PDF prints the knee model's limitations from their one source
(engine.knee.validation_statements), the same sentences the page reads from ``GET /api/v1/reference``.
The whole knee PDF of a planned knee is checked end to end in tests/integration/test_knee_plans.py."""

from __future__ import annotations

import io

from reportlab.lib.styles import getSampleStyleSheet
from reportlab.platypus import SimpleDocTemplate

from tests.factories import pdf_words


def test_the_pdf_prints_the_stated_limitations():
    from backend.reports import knee_limitations_paragraphs
    from engine.knee import validation_statements

    buffer = io.BytesIO()
    SimpleDocTemplate(buffer).build(knee_limitations_paragraphs(getSampleStyleSheet()))
    text = pdf_words(buffer.getvalue())
    assert "Knee model: limitations and validation" in text
    sentences = validation_statements.limitations()
    assert validation_statements.sensitivity_note() in sentences
    for sentence in sentences:
        assert sentence in text, sentence[:60]


def test_every_ligament_set_has_its_words_and_its_slack_lengths_said():
    """Each set ``engine.knee.ligaments.load_ligaments`` accepts (``LIGAMENT_SETS``) has words in the PDF (no
    engine name printed); without the patient's own calibration the PDF says whether the set's slack lengths
    are nominal or were calibrated on another patient's walking (``jw_calibrated``)."""
    from backend.reports import LIGAMENT_SET_WORDS, calibration_paragraphs
    from engine.knee.constants import CALIBRATED_LIGAMENT_SETS, DEFAULT_LIGAMENT_SET, LIGAMENT_SETS

    assert set(LIGAMENT_SET_WORDS) == set(LIGAMENT_SETS) and DEFAULT_LIGAMENT_SET in LIGAMENT_SETS
    assert all(words and not any(engine_name in words for engine_name in ("jw_", "dm", "JW"))
               for words in LIGAMENT_SET_WORDS.values())
    assert all("walking" in LIGAMENT_SET_WORDS[name] for name in CALIBRATED_LIGAMENT_SETS)
    style = getSampleStyleSheet()["BodyText"]
    for name in LIGAMENT_SETS:
        buffer = io.BytesIO()
        SimpleDocTemplate(buffer).build(calibration_paragraphs(None, style, name))
        text = pdf_words(buffer.getvalue())
        if name in CALIBRATED_LIGAMENT_SETS:
            assert "calibrated on another patient's measured knee forces in walking" in text, text
        else:
            assert "nominal slack lengths" in text, text
