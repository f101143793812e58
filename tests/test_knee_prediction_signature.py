"""A knee_evaluation's stored prediction (``KneeLoadCase.prediction``) is unpickled only when its
signature under the service's secret key matches: a row written or changed without the key is refused
before ``pickle.loads`` runs, and the placement predicts again."""

from __future__ import annotations

import pickle
import zlib

import pytest

from worker.runners.knee.jobs import prediction_bytes, prediction_of_bytes


class _Boom:
    def __reduce__(self):
        return (pytest.fail, ("an unsigned pickle was loaded",))


def test_a_signed_prediction_reads_back():
    value = {"time_s": [0.0, 0.1], "note": "any picklable prediction"}
    assert prediction_of_bytes(prediction_bytes(value)) == value


def test_a_changed_or_unsigned_row_is_refused_before_unpickling():
    stored = prediction_bytes({"a": 1})
    changed = stored[:-1] + bytes([stored[-1] ^ 1])
    forged = b"\0" * 32 + zlib.compress(pickle.dumps(_Boom()))
    for content in (changed, forged, stored[32:]):
        with pytest.raises(ValueError, match="signature"):
            prediction_of_bytes(content)
