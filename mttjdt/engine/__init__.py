"""Where model and tracker meet: training (``train``), streaming inference (``infer``), export and benchmarks.

Training API (``mttjdt.engine.train``): ``TrainConfig``, ``named_config("cpu" | "paper")``,
``train(data_dir, out_dir, cfg, resume=False, backbone_weights=None) -> dict``, ``evaluate_detections(...)``.
Submodules are imported on demand (this package imports nothing heavy).
"""
