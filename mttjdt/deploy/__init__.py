"""Deployment: the network as ONNX graphs, their static int8 variant, and ONNX Runtime and OpenVINO as streaming
backends.

- ``export``: ``export_model`` / ``export_checkpoint`` (backbone + head graphs, ``model.json`` with hashes);
- ``quantize``: ``quantize_export`` (static int8 QDQ calibrated on frame pairs; 7- or 8-bit weights);
- ``onnx_backend``: ``OnnxBackend`` (and ``ExportedGraphBackend``, what every runtime of the export shares) behind
  the same protocol as ``mttjdt.infer.stream.TorchBackend``;
- ``openvino_backend``: ``OpenVinoBackend``, the same export compiled by OpenVINO (fp32, bf16, int8);
- ``accuracy``: int8's MOTA / IDF1 against fp32 measured on a tune split and recorded in ``model.json``.

May import: ``mttjdt.model`` and the top-level helpers (``mttjdt.precision`` for the engine choice); ``accuracy``
also tracks and scores a split (``mttjdt.data``, ``mttjdt.infer``, ``mttjdt.tracking``, ``mttjdt.eval``).
"""
