"""Tests of the command line (posture.cli)."""
