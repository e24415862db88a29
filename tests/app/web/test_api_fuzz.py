"""Property-based fuzzing of the web API from its own OpenAPI schema (schemathesis + hypothesis):
valid and deliberately invalid requests against a real server. No request may get a 5xx,
put a non-finite number into the world, or stop the live loop."""

from __future__ import annotations

import math
import time

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode

from app.server import PlaygroundServer

pytestmark = pytest.mark.slow  # hundreds of generated requests

FUZZ_EXAMPLES = 20
"""Generated requests per operation and generation mode."""


@pytest.fixture(scope="module")
def live():
    with PlaygroundServer(
        policy="random", initial_condition="random", auto_restart=True, restart_delay_s=0.2
    ) as server:
        yield server


@pytest.fixture(scope="module")
def api_schema(live):
    return schemathesis.openapi.from_dict(live.app.openapi())


def non_finite(value, path="state"):
    """Paths of the non-finite numbers inside a JSON value."""
    if isinstance(value, float) and not math.isfinite(value):
        return [path]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in non_finite(v, f"{path}.{k}")]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in non_finite(v, f"{path}[{i}]")]
    return []


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE], ids=lambda m: m.value)
def test_fuzzed_requests_never_get_5xx_nor_corrupt_the_world(live, api_schema, mode):
    operations = [result.ok() for result in api_schema.get_all_operations()]
    labels = [op.label for op in operations]
    assert {
        "POST /api/spin",
        "POST /api/reset",
        "POST /api/perturb",
        "GET /api/episodes/{episode_id}/telemetry",
    } <= set(labels), labels
    seen = []

    @settings(max_examples=FUZZ_EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    def check(case):
        response = case.call(base_url=live.url, timeout=60)
        seen.append(response.status_code)
        assert response.status_code < 500, (case.method, case.path, case.body, response.text)
        if response.status_code >= 400:
            assert response.json()["detail"], "an error must say why"
        assert non_finite(live.session.snapshot()) == [], (case.method, case.path, case.body)
        assert live.session.running

    for operation in operations:
        if mode is GenerationMode.NEGATIVE and not (operation.body or operation.path_parameters or operation.query):
            continue  # nothing to get wrong
        given(case=operation.as_strategy(generation_mode=mode))(check)()
    assert seen
    if mode is GenerationMode.NEGATIVE:
        assert sum(400 <= code < 500 for code in seen) > len(seen) / 2, "negative cases should mostly be refused"


def test_the_loop_still_steps_after_the_fuzzing(live):
    with httpx.Client(base_url=live.url, timeout=30.0) as api:
        assert api.post("/api/reset", json={"preset": "ic2"}).status_code == 200
        assert api.post("/api/resume").status_code == 200
        assert api.post("/api/speed", json={"factor": 2}).status_code == 200
        t0 = api.get("/api/state").json()["time"]
        time.sleep(1.0)
        state = api.get("/api/state").json()
    assert state["time"] > t0 + 0.5 and state["phase"] == "running"
    assert non_finite(state) == [] and live.session.running
