"""``relayid.harmonics`` against the truth (see tests/test_harmonics_mutants.py)."""
