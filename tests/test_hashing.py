"""The hashes of specs and provenance keys are stored in archives: pinned here, they
must not change when the code that computes them moves (a changed hash makes every
stored run stale)."""

from heaparchive._hashing import canonical_sha256, floats_by_type
from heaparchive.pipeline import provenance
from heaparchive.pipeline.spec import DecodeStep, load_spec, parse_spec

META = {"camera": {"fps": 30.0, "px_per_cm": 12}, "cell": {"length_cm": 40, "width_cm": 1.0}, "feed": {"F": 2}}


def test_standard_spec_hashes_are_pinned():
    # re-pinned when the transition step gained open_tol_cm (the open end where the toe holds the lip, issue 25 §4)
    s = load_spec("standard")
    assert s.sha256 == "1f8f8c745005dcf9b365f20b30f54f353a20ca06cb7b6cfe915bdf6041d1ea2b"
    assert s.step_sha256() == {
        "decode": "a1c3607e3490c86c3291a071d2d96bee9c09dd5327a379064a2534d578daab74",
        "measure": "a33338d88a9d4123b53a05b609ba340baf70a8cac0934c90c4d77f90af90529c",
        "transition": "622403fd5f3874418ef9c477610fa02df8288bc2fa4480ae9010bb60fbc2cab0",
        "products": "d399dfea8f522c9d776f5c22afcb4ce15349cf7bf7bb675b00ff111d4afb5f1b",
    }


def test_provenance_keys_are_pinned(monkeypatch):
    # pinned at the step versions they were computed with, so that a version bump does not hide a hashing change
    monkeypatch.setattr(provenance, "STEP_VERSIONS", {"measure": "6", "analysis": "2"})
    s = load_spec("standard")
    m = provenance.measure_key(s, "ab" * 32, META)
    assert m == "319552b98da061103d7e8d76af2dede18b8c2f7df2f9e146f9145c480496ef68"
    assert provenance.analysis_key(s, m, META, "cd" * 32) == "b98e9c0d936d4d719e527e6da6f217d102c1aaa0fe3616aef27effd6b9d7eba3"
    assert provenance.analysis_key(s, m, META, None) == "eea63f6663153441d25c58667320f9356043d937bb3566e9c0e88b4d23060cda"
    q = load_spec("quick")
    assert q.sha256 == "bcc2888cc00bbad76bdb296012de4227c0600b395aa37d90af6f70bad656df8a"
    assert provenance.measure_key(q, "ab" * 32, META) == "4367988cdac5f228a677ca3958dd93514ca8e8df4649e24c8e51e58a9e288b12"


def test_an_int_for_a_float_parameter_hashes_as_that_float(monkeypatch):
    monkeypatch.setattr(provenance, "STEP_VERSIONS", {"measure": "6", "analysis": "2"})
    a = parse_spec({"name": "x", "decode": {"stride": 2, "background_s": 1}})
    b = parse_spec({"name": "x", "decode": {"stride": 2, "background_s": 1.0}})
    assert a.sha256 == b.sha256 == "4527f7adad940903f8d2439365d3ccc6e5d6c861ba4723828d95beedcacd7910"
    assert provenance.measure_key(a, "00", META) == "c92c7e1f00d75fef6646867857bb20ccb3066830b00010bcb03b541fcb50f168"
    assert floats_by_type(DecodeStep, {"background_s": 1, "stride": 2, "roi_only": True, "other": 3}) == \
        {"background_s": 1.0, "stride": 2, "roi_only": True, "other": 3}


def test_canonical_sha256_ignores_key_order():
    assert canonical_sha256({"a": 1, "b": [1.0, None]}) == canonical_sha256({"b": [1.0, None], "a": 1})
    assert canonical_sha256({"a": object}, default=str) == canonical_sha256({"a": str(object)})
