"""Overhead tracker, a SwisTrack substitute. Knows nothing of ``testbed``."""
