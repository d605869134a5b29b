import numpy as np
import pytest

from pssim.policy import Policy


def target_seeking_H(m: int = 15, eps: float = 1e-3) -> np.ndarray:
    """A hand-set H: turn hardest towards the target, straight when it is ahead."""
    H = np.full((9, m), eps)
    for s in range(9):
        H[s, {0: 0, 1: (m - 1) // 2, 2: m - 1}[s % 3]] = 1.0
    return H


@pytest.fixture
def seeking_policy() -> Policy:
    return Policy(target_seeking_H())
