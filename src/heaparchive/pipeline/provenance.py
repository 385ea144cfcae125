"""Provenance keys: when are a run's products current?

Each stage's key hashes exactly what its output depends on:
  measure  = input video sha256 + camera/cell metadata + decode, measure and
             products parameters + the measure code version
  analysis = measure key + transition parameters + rig log + feed metadata +
             the analysis code version
A changed transition threshold changes only the analysis key, so the video is
not decoded again; a new video or a new segmentation changes both.

Parameters are hashed by value: a float parameter written as `1` or `1.0` in
a spec is the same parameter and gives the same key. `decode.chunk_frames`
(frames per Dask task) is left out: it decides how the work is split, not
what comes out (chunks are decoded with exact seeks and put back in frame
order, so the products are bit-identical for any chunking, worker count or
scheduler; tests/pipeline/test_reprocess_scheduler.py checks it).
"""

from __future__ import annotations

from dataclasses import asdict

from .. import __version__
from .._hashing import canonical_sha256, floats_by_type
from .spec import PipelineSpec

#: The code version of each stage, hashed into its key: bumped when the stage's output changes
#: (what each version changed: docs/architecture.md, "Step versions").
STEP_VERSIONS = {"measure": "9", "analysis": "6"}


def _sha(obj) -> str:
    return canonical_sha256(obj, default=str)


def _measure_params(spec: PipelineSpec) -> dict:
    from ..measure import MeasureParams

    return floats_by_type(MeasureParams, spec.measure)


def _transition_params(spec: PipelineSpec) -> dict:
    from ..analysis.transition import TransitionParams

    return floats_by_type(TransitionParams, spec.transition)


#: decode parameters that change how the work is split, not its result
EXECUTION_ONLY = ("chunk_frames",)


def _decode_params(spec: PipelineSpec) -> dict:
    d = floats_by_type(type(spec.decode), asdict(spec.decode))
    return {k: v for k, v in d.items() if k not in EXECUTION_ONLY}


_SPEC_PARTS: dict[int, tuple[PipelineSpec, dict]] = {}


def _spec_parts(spec: PipelineSpec) -> dict:
    """The spec's hashed parameters, worked out once per spec object (frozen): planning
    10 000 runs asks for them 20 000 times (about 1 ms each)."""
    held = _SPEC_PARTS.get(id(spec))
    if held is None or held[0] is not spec:
        held = _SPEC_PARTS[id(spec)] = (spec, {"decode": _decode_params(spec), "measure": _measure_params(spec),
                                               "products": asdict(spec.products),
                                               "transition": _transition_params(spec)})
    return held[1]


def measure_key(spec: PipelineSpec, input_sha256: str, meta: dict) -> str:
    p = _spec_parts(spec)
    return _sha({"input": input_sha256, "camera": meta.get("camera"), "cell": meta.get("cell"),
                 "decode": p["decode"], "measure": p["measure"],
                 "products": p["products"], "version": STEP_VERSIONS["measure"]})


def analysis_key(spec: PipelineSpec, m_key: str, meta: dict, rig_sha256: str | None) -> str:
    return _sha({"measure": m_key, "transition": _spec_parts(spec)["transition"], "feed": meta.get("feed"),
                 "cell": meta.get("cell"), "rig": rig_sha256, "version": STEP_VERSIONS["analysis"]})


def build(spec: PipelineSpec, *, input_sha256: str, m_key: str, a_key: str, input_snapshot: str,
          measure_reused: bool) -> dict:
    return {
        "pipeline": spec.name, "pipeline_sha256": spec.sha256, "pipeline_spec": spec.to_dict(),
        "code_version": __version__, "input_sha256": input_sha256, "input_snapshot": input_snapshot,
        "steps": {
            "measure": {"key": m_key, "code_version": STEP_VERSIONS["measure"], "sha256": spec.step_sha256()["measure"],
                        "reused": measure_reused},
            "analysis": {"key": a_key, "code_version": STEP_VERSIONS["analysis"],
                         "sha256": spec.step_sha256()["transition"]},
        },
    }


def stale_stages(provenance: dict | None, m_key: str, a_key: str) -> tuple[bool, bool]:
    """(measure stale?, analysis stale?) for stored provenance against the wanted keys."""
    steps = (provenance or {}).get("steps", {})
    m_stale = steps.get("measure", {}).get("key") != m_key
    a_stale = m_stale or steps.get("analysis", {}).get("key") != a_key
    return m_stale, a_stale
