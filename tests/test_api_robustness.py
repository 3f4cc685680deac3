"""The Python API refuses bad input as clearly as the CLI and never loses a measurement
(issue 28): every case of `api_cases.all_cases()` must be a clear error or a right result.
The count table over the API cases (and the CLI's `robustness_cases`) is printed at the
end of the run (`conftest.pytest_terminal_summary`)."""

from collections import Counter

import pytest

from api_cases import all_cases, classify, make_fixtures

CASES = all_cases()
#: outcomes of this run, for the terminal summary's count table
OUTCOMES: Counter = Counter()


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory):
    return make_fixtures(tmp_path_factory.mktemp("api"))


def test_there_are_at_least_300_api_cases():
    assert len(CASES) >= 300
    assert len({c.name for c in CASES}) == len(CASES), "case names must be unique"


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_api_case(case, fixtures):
    got, detail = classify(case, fixtures)
    OUTCOMES[got] += 1
    want = "clear" if case.expect == "error" else "ok"
    assert got == want, f"{case.name}: {got}: {detail}"
