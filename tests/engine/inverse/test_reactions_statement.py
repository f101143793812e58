"""The sentence a surgeon reads beside a recorded motion's hip forces (``engine.inverse.reactions``):
which ground reactions were measured, with the validation figures (those figures are recomputed
from the data in ``test_plates_sit_to_stand.py``)."""

from __future__ import annotations

import pytest

from engine.inverse.reactions import PLATES_VALIDATION, reactions_statement


def test_measured_plates_name_the_chair_and_the_opensim_comparison():
    words = reactions_statement("measured", chair_estimated=True)
    assert words.startswith("Ground reactions: measured with force plates. While seated, the chair's share")
    assert ("differed from those of OpenSim 4.6, an independent musculoskeletal program, by \u22123 to \u22122 % "
            "(left hip) and \u22122 to 0 % (right hip) at each rise's peak") in words
    assert "chair" not in reactions_statement("measured")  # a walk: no seat, nothing estimated


def test_estimated_reactions_say_how_far_the_estimate_was_off():
    words = reactions_statement("estimated")
    assert "no force plates were recorded" in words
    assert "5.9–6.3 cm (RMS)" in words and "1.4–1.5 × the measured one" in words and "(0.74 × body weight RMS after seat-off)" in words
    assert "likely overestimates" in words


def test_an_unknown_source_is_refused():
    with pytest.raises(ValueError, match="measured or estimated"):
        reactions_statement("guessed")


def test_no_internal_names_reach_the_surgeon():
    for source in ("measured", "estimated"):
        words = reactions_statement(source, chair_estimated=True)
        for internal in ("STS1", "grf", "subject 4", "_", "BW "):
            assert internal not in words
    assert PLATES_VALIDATION.rises == 5
