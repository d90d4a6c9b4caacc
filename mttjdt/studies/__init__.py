"""Studies: the answers the workbench gives, built on everything below.

- ``demo``: the main job (``mttjdt demo``); ``ablate``: the paper's Table 2 and the tracker-level ablation
  (``mttjdt ablate``); ``analyze``: Fig. 7 characteristics against MOTA/IDF1 (``mttjdt analyze``);
  ``paper_tables``: the paper's own numbers, for comparison; ``errors``: why each error happened and what each
  repair gains (``mttjdt analyze --errors``); ``sweep``: one factor at a time, with its statistics (``stats``);
  ``tracker_parts``: each part of ChainingX switched off alone; ``report``: the results pages' numbers written
  from their CSVs (``mttjdt report``).

May import every package of ``mttjdt`` except ``cli``; ``viewer`` only inside functions (the recording of a demo).
"""
