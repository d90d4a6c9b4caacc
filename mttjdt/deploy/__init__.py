"""Deployment: the network as ONNX graphs, their static int8 variant, and ONNX Runtime as a streaming backend.

- ``export``: ``export_model`` / ``export_checkpoint`` (backbone + head graphs, ``model.json`` with hashes);
- ``quantize``: ``quantize_export`` (static int8 QDQ calibrated on frame pairs; 7- or 8-bit weights);
- ``onnx_backend``: ``OnnxBackend`` behind the same protocol as ``mttjdt.infer.stream.TorchBackend``.

May import: ``mttjdt.model`` and the top-level helpers (``mttjdt.precision`` for the engine choice).
"""
