"""Benchmarks that print numbers (``mttjdt bench ...``): speed targets live here, not in timed tests.

- ``model``: per-stage speed of the streaming pipeline per engine and resolution (``mttjdt bench model``);
- ``camera``: ChainingX vs ByteTrack under real camera motion (``mttjdt bench tracker --camera-motion``).

May import everything below it (data, model, tracking, eval, infer, deploy, train); nothing above (gpu, studies).
"""
