"""schemathesis against a real ``airship-studio serve`` on loopback: every operation of its
OpenAPI document, generated valid and invalid requests, every check (``--checks all``);
bounded to :data:`EXAMPLES` examples per operation, derandomized, no deadline."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import CHECKS, load_all_checks

from tests.server.conftest import Served, start_studio
from tests.server.test_recording_util import fly

#: generated requests per operation and generation mode (valid, invalid)
EXAMPLES = 30
#: operations whose body has rules its schema cannot say (a task spec's fields, a
#: calibration's min < centre < max, a finished sweep, learner parameters, a file's
#: content): a schema-valid request may be refused with a 422 naming the rule, so for
#: them positive_data_acceptance ("valid data → 2xx/404/409") also admits 422
RULES_BEYOND_SCHEMA = {
    "POST /api/flight/start",
    "PUT /api/flight/calibration",
    "POST /api/flight/calibration/capture",
    "POST /api/training",
    "POST /api/missions",
    "POST /api/sweeps",
    "POST /api/recordings",
    "PUT /api/replay",
    "POST /api/replay",
}

#: requests sent, per operation (the run's size, checked at the end)
SENT: dict[str, int] = {}

load_all_checks()
ALL_CHECKS = CHECKS.get_all()
POSITIVE = CHECKS.get_one("positive_data_acceptance")


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    root: Path = tmp_path_factory.mktemp("schemathesis")
    fly(root / "recordings", "flown", seconds=1.0)
    s = start_studio(root)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def api_schema(served: Served) -> schemathesis.BaseSchema:
    return schemathesis.openapi.from_url(f"http://127.0.0.1:{served.port}/openapi.json")


schema = schemathesis.pytest.from_fixture("api_schema")


@schema.parametrize()
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)
def test_api(case: schemathesis.Case) -> None:
    label = f"{case.operation.method.upper()} {case.operation.path}"
    SENT[label] = SENT.get(label, 0) + 1
    if label in RULES_BEYOND_SCHEMA:
        response = case.call_and_validate(checks=ALL_CHECKS, excluded_checks=[POSITIVE])
        assert response.status_code < 500
    else:
        case.call_and_validate(checks=ALL_CHECKS)


def test_the_run_covered_every_operation(api_schema: schemathesis.BaseSchema) -> None:
    """Runs after test_api: every operation was sent requests, a few hundred in all."""
    operations = {
        f"{op.method.upper()} {op.path}"
        for op in (result.ok() for result in api_schema.get_all_operations())
    }
    assert set(SENT) == operations, (operations - set(SENT), set(SENT) - operations)
    assert sum(SENT.values()) >= 10 * len(operations)
