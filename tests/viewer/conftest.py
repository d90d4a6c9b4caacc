"""Fixtures of the viewer tests (the hand-made data lives in viewer_fixtures.py)."""

from viewer_fixtures import fake_split, results_dir, split  # noqa: F401  (pytest fixtures)
