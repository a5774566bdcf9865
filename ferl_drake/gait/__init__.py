"""Gait analysis: rollout records, gait metrics and classes, limit cycles, push robustness."""
