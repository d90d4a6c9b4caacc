"""Streaming inference: frames in, tracks out — the one place where the model and the tracker meet.

- ``stream``: ``TorchBackend``, ``OnlineTracker`` (one backbone run per frame, the feature cache), ``track_sources``
  (resumable result files), the detection cache and ``retrack_cache``;
- ``sources``: frames from a VisDrone sequence, an image folder or a video.

The ONNX Runtime backend is in :mod:`mttjdt.deploy.onnx_backend`; the precision choice in :mod:`mttjdt.precision`.
May import: ``mttjdt.data``, ``mttjdt.model``, ``mttjdt.tracking``, ``mttjdt.eval`` and the top-level helpers.
"""
