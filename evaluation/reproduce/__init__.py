"""The paper's reproduction suite (issue 9): calibration of the lost numbers, the full protocol,
REPRODUCTION.md. See :mod:`.calibrate` and :mod:`.targets`."""
