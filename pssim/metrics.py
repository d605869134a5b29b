"""The paper's indicators (Section 2.3): re-exported from :mod:`pssim.model.metrics`, their one implementation."""

from .model.metrics import (aligned_box, average_certainty, average_entropy, elongation, polarization,  # noqa: F401
                            probability_table, row_entropies)
