"""IEEE 802.15.4-like radio medium. Knows nothing of ``testbed``."""
