"""mttjdt: a workbench for real-time UAV multi-object tracking with joint detection and tracking.

Importing the package is cheap: nothing heavy (torch, rerun, cv2) is imported here. The stages live in
subpackages and import one way: ``geometry``/``config`` <- ``data``, ``tracking``, ``eval`` <- ``model``,
``losses`` <- ``engine`` <- ``cli``.
"""

__version__ = "0.1.0"

from mttjdt.errors import MttjdtError, InputError  # noqa: E402  (light, no dependencies)

__all__ = ["__version__", "MttjdtError", "InputError"]
