import pytest

from pssim.policy import Policy, target_seeking_H  # noqa: F401  (re-exported for tests)


@pytest.fixture
def seeking_policy() -> Policy:
    return Policy(target_seeking_H())
