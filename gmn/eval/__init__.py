"""Evaluation: metrics, episode runners, reports."""
