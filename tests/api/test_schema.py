"""Property-based tests from the OpenAPI schema (schemathesis): every operation, a bounded
number of generated requests as an admin of every site: no server error, and every response
matches its documented schema."""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance
from tests.api.conftest import World

#: Generated requests per operation (about 20 operations, two databases: well under a minute).
EXAMPLES = 6


def test_api_schema(world: World) -> None:
    schema = schemathesis.openapi.from_asgi("/openapi.json", world.app)
    token = world.tokens["boss"]
    seen = 0
    for result in schema.get_all_operations():
        operation = result.ok()
        _check(
            operation,
            {} if operation.path == "/api/login" else {"Authorization": f"Bearer {token}"},
        )
        seen += 1
    assert seen >= 18


def _check(operation: schemathesis.APIOperation, headers: dict[str, str]) -> None:
    calls: list[int] = []

    @given(case=operation.as_strategy())
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    def run(case: schemathesis.Case) -> None:
        calls.append(1)
        case.call_and_validate(
            headers=headers, checks=[not_a_server_error, response_schema_conformance]
        )

    run()
    assert calls, operation.path
