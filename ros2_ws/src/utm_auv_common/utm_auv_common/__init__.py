"""Shared by the UTM-AUV simulator and the onboard packages (no dependency on either)."""
