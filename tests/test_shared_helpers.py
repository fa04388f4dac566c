"""The helpers written once for the whole tree: their contracts, on small closed cases."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from comanip.services.runtime import log_throttle
from comanip.services.runtime.closing import Closing
from comanip.services.runtime.decoding import decoded_replies
from comanip.services.runtime.log_throttle import LogThrottle
from comanip.services.runtime.mappings import deep_merge

from comanip._typing import checked_unit_vector, frozen, unit_vector
from comanip.codec import DecodeError, encode
from comanip.errors import ParameterError, ShapeError
from comanip.messages import FaultStatus


def test_the_throttle_lets_one_record_a_kind_through_per_interval_and_counts_the_rest(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    now = [100.0]
    monkeypatch.setattr(log_throttle.time, "monotonic", lambda: now[0])
    throttle = LogThrottle(interval=1.0)
    assert throttle.allow("gap") == ""
    assert throttle.allow(("key", "gap")) == ""  # another kind: its own slot
    now[0] += 0.5
    assert throttle.allow("gap") is None
    assert throttle.allow("gap") is None
    now[0] += 0.5
    assert throttle.allow("gap") == " (2 more since the last report)"
    now[0] += 1.0
    assert throttle.allow("gap") == ""


def test_deep_merge_merges_nested_tables_and_changes_neither_argument() -> None:
    base = {"zenoh": {"mode": "client", "connect": ["a"]}, "robot": "ur5", "rate": 125}
    override = {"zenoh": {"connect": ["b"]}, "rate": {"hz": 500}}
    merged = deep_merge(base, override)
    assert merged == {
        "zenoh": {"mode": "client", "connect": ["b"]},
        "robot": "ur5",
        "rate": {"hz": 500},
    }
    assert base == {"zenoh": {"mode": "client", "connect": ["a"]}, "robot": "ur5", "rate": 125}
    assert override == {"zenoh": {"connect": ["b"]}, "rate": {"hz": 500}}


def test_unit_vectors_scale_or_refuse() -> None:
    np.testing.assert_array_equal(unit_vector([0.0, 3.0, 4.0], "d"), [0.0, 0.6, 0.8])
    with pytest.raises(ParameterError, match="d: a zero vector has no direction"):
        unit_vector([0.0, 0.0, 0.0], "d")
    with pytest.raises(ShapeError, match="d: expected shape 3"):
        unit_vector([1.0, 0.0], "d")
    n = checked_unit_vector([0.0, 0.0, 1.0 + 1e-7], "n")
    assert float(n @ n) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ShapeError, match=r"n: must be a unit vector, \|n\| = 1.001"):
        checked_unit_vector([0.0, 0.0, 1.001], "n")


def test_frozen_is_a_read_only_float_copy() -> None:
    source = np.array([1, 2, 3])
    out = frozen(source)
    assert out.dtype == np.float64 and not out.flags.writeable
    source[0] = 7
    np.testing.assert_array_equal(out, [1.0, 2.0, 3.0])


class _Held(Closing):
    def __init__(self) -> None:
        self.closed = 0

    def close(self) -> None:
        self.closed += 1


def test_closing_closes_once_on_leaving_the_block_even_by_an_exception() -> None:
    with _Held() as held:
        assert held.closed == 0
    assert held.closed == 1
    other = _Held()
    with pytest.raises(RuntimeError), other:
        raise RuntimeError("boom")
    assert other.closed == 1


def test_decoded_replies_skip_errors_and_report_bad_payloads() -> None:
    good = FaultStatus(stamp=1.0, seq=1, service="safety", faults=())
    replies = [
        SimpleNamespace(ok=None),
        SimpleNamespace(ok=SimpleNamespace(payload=b"\x00not msgpack")),
        SimpleNamespace(ok=SimpleNamespace(payload=encode(good))),
    ]
    bad: list[DecodeError] = []
    assert list(decoded_replies(replies, FaultStatus, bad.append)) == [good]
    assert len(bad) == 1
