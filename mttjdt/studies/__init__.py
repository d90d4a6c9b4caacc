"""Studies: the answers the workbench gives, built on everything below.

- ``demo``: the main job (``mttjdt demo``); ``ablate``: the paper's Table 2 and the tracker-level ablation
  (``mttjdt ablate``); ``analyze``: Fig. 7 characteristics against MOTA/IDF1 (``mttjdt analyze``);
  ``paper_tables``: the paper's own numbers, for comparison.

May import every package of ``mttjdt`` except ``cli``; ``viewer`` only inside functions (the recording of a demo).
"""
