"""TrackEval is the reference the HOTA tests compare against; it is part of the test set-up, never optional.

``make venv`` installs it (``pip install --no-deps trackeval==1.3.0``: its declared requirements include
opencv-python, which would clash with opencv-python-headless, and none of them is needed for HOTA). A set-up that
lacks it fails these tests with that command instead of skipping them.
"""

from __future__ import annotations

import importlib.util

import pytest

INSTALL = "pip install --no-deps trackeval==1.3.0"


def require_trackeval():
    """Import TrackEval or fail the test, saying how to install it."""
    if importlib.util.find_spec("trackeval") is None:
        pytest.fail(f"TrackEval (the HOTA reference) is missing: {INSTALL} (make venv does this)", pytrace=False)
    import trackeval

    return trackeval
