"""OpenAPI fuzz (schemathesis, in-process ASGI) of the storage routes: no 5xx, ever.

The schema is loaded from the running app object (no server); each operation's
schemathesis strategy is run through Hypothesis, bounded to ``MAX_EXAMPLES`` examples,
derandomised (deterministic). Requests carry an admin token so they reach the handlers.
The camera and proposer endpoints (``POST /captures``, ``POST /captures/{id}/proposals``)
are excluded — each call renders a scene or runs the proposer; they have explicit tests.
"""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from tests.integration.db_helpers import Api, capture_with_proposals, make_ctx

MAX_EXAMPLES = 5
OWN_ROUTES = r"^/api/v1/(operators|objects|captures|pairs|trials)(?!.*(thumbnail|preview))"
SLOW = r"^/api/v1/captures(/\{capture_id\}/proposals)?$"


@pytest.fixture(scope="module")
def fuzz_api(tmp_path_factory):
    ctx = make_ctx(tmp_path_factory.mktemp("fuzz") / "data")
    for i in range(3):  # so the fuzzer's small ids hit others than the admin
        from tests.integration.db_helpers import add_operator

        add_operator(ctx, f"filler{i}")
    api = Api(ctx)
    capture_with_proposals(ctx, api.operator, n=3)
    yield api
    ctx.close()


def _operations(app):
    schema = schemathesis.openapi.from_asgi("/api/openapi.json", app)
    schema = schema.include(path_regex=OWN_ROUTES).exclude(method="POST", path_regex=SLOW)
    return [r.ok() for r in schema.get_all_operations()]


def test_no_server_errors(fuzz_api):
    headers = fuzz_api.headers(admin=True)
    ops = _operations(fuzz_api.app)
    assert len(ops) >= 15  # every storage route is in the schema
    failures: list[str] = []
    for op in ops:
        @given(case=op.as_strategy())
        @settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True, database=None,
                  suppress_health_check=list(HealthCheck))
        def run(case):
            try:
                response = case.call(headers=headers)
            except Exception as exc:  # noqa: BLE001 - an unhandled server error
                failures.append(f"{case.method} {case.formatted_path} raised {exc!r:.300}")
                return
            if response.status_code >= 500:
                failures.append(f"{case.method} {case.formatted_path} "
                                f"body={case.body!r:.200} -> {response.status_code}: "
                                f"{response.text[:300]}")

        run()
    assert failures == []
