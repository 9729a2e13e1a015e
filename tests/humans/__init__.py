"""Tests of posture.humans: models, kinematics, loading, DH tables and scaling."""
