"""Training the network and turning a run into a model users can pick.

- ``loop``: ``TrainConfig``, ``named_config("cpu" | "paper")``, ``train(data_dir, out_dir, cfg, ...)`` (bf16 where
  native, resumable, DDP), ``load_train_config``;
- ``state``: the resumable training state (``last.pt``); ``ema``: the weights' moving average;
- ``detection_eval``: held-out detection AP / precision / recall; ``thresholds``: per-class detection thresholds
  chosen on a validation split; ``package``: a checkpoint made into a packaged model (fp16 + card).

May import: ``mttjdt.data``, ``mttjdt.model``, ``mttjdt.losses``, ``mttjdt.tracking``, ``mttjdt.eval``,
``mttjdt.infer`` and the top-level helpers; nothing above (bench, gpu, studies, cli). Submodules are imported on
demand: this package imports nothing heavy.
"""
