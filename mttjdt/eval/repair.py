"""Repairs of tracking errors on ground-truth identity: each removes exactly the errors it is given and creates none
where no other error touches the same boxes, so the evaluator's score of the repaired results says what those
errors cost (as TIDE's dAP does for detection).

The errors are the rows of :func:`mttjdt.eval.attribution.attribute_errors` (their ``repair`` and ``pair`` columns),
the matching is the event log they came from (:func:`mttjdt.eval.event_log`). An *object* is a ground-truth track
of one category (``gt_id``, ``category``), as the VisDrone protocol splits it; result rows are found by
``(frame, track id, category)``.

* ``drop`` (a duplicate or background false positive, or any false positive when pairs are not used): its row goes.
* ``relabel_class`` (a wrong-class false positive and the miss of another class it covers): the row takes the
  miss's category, so it matches that object: one FP and one FN fewer.
* ``move_box`` (a mislocalised false positive and the miss of its class it overlaps): the row takes the miss's
  box: one FP and one FN fewer.
* ``insert`` (any other miss): the ground-truth box is added under the identity that carries the object elsewhere
  -- the track matched to it last before the miss, else first after it -- so no new switch arises; a fresh
  identity per object only when none carries it or that identity already has a row in the frame.
* ``relabel_identity`` (an ID switch): the object's matched rows are cut into fragments where their track id
  changes; the fragments on the two sides of each repaired switch are joined and given one fresh identity, so the
  evaluator counts no switch there. :func:`one_identity_per_object` gives every object's matched rows their own
  identity (every switch repaired, and every identity transfer, which IDF1 counts and MOTA does not).

Box format of the rows: VisDrone ``(frame, id, x, y, w, h, score, category, truncation, occlusion)``, ``(R, 10)``.
"""

from __future__ import annotations

import numpy as np

from mttjdt.errors import InputError

__all__ = ["repair_errors", "repair_all", "one_identity_per_object", "matched_fragments", "repair_family",
           "REPAIR_FAMILIES"]

#: The rows of a repair table: every error belongs to exactly one (:func:`repair_family`).
REPAIR_FAMILIES: tuple[str, ...] = ("id_switch", "missed", "wrong_class", "mislocalised", "duplicate", "background")

_KEY_COLUMNS = ("frame", "kind", "gt_id", "track_id", "category")


def repair_family(errors):
    """Per error row, the repair that removes it (:data:`REPAIR_FAMILIES`): an ID switch -> ``id_switch``; a false
    positive -> its type (``wrong_class``, ``mislocalised``, ``duplicate``, ``background``); a miss -> its pair's
    type when paired with a false positive, else ``missed``. A pandas Series aligned with ``errors``."""
    import pandas as pd

    if len(errors) == 0:
        return pd.Series([], index=errors.index, dtype=object)
    fam = errors["cause"].where(errors["kind"] == "FP", "missed").astype(object)
    fam = fam.mask(errors["kind"] == "IDSW", "id_switch")
    fp_paired = errors[(errors["kind"] == "FP") & (errors["pair"] >= 0)]
    pair_type = dict(zip(zip(fp_paired["pair"], _seq_col(fp_paired)), fp_paired["cause"]))
    fn = errors["kind"] == "FN"
    keys = list(zip(errors["pair"], _seq_col(errors)))
    fam[fn] = [pair_type.get(k, "missed") if k[0] >= 0 else "missed" for k, is_fn in zip(keys, fn) if is_fn]
    return fam


def _seq_col(errors):
    """The ``sequence`` column where the table holds several sequences (pairs are numbered per sequence)."""
    return errors["sequence"] if "sequence" in errors.columns else [""] * len(errors)


def _check(result_rows, events) -> np.ndarray:
    res = np.array(result_rows, dtype=np.float64, copy=True).reshape(-1, 10)  # (R, 10)
    missing = set(_KEY_COLUMNS) - set(events.columns)
    if missing:
        raise InputError(f"events: expected the event log of mttjdt.eval.event_log, missing columns {sorted(missing)}")
    return res


def _row_index(res: np.ndarray) -> dict[tuple[int, int, int], int]:
    """(frame, track id, category) -> row of ``res`` (the last one where the file repeats a key, as the
    evaluator keeps it)."""
    return {(int(r[0]), int(r[1]), int(r[7])): i for i, r in enumerate(res)}


def matched_fragments(events) -> dict[tuple[int, int], list[tuple[int, int, int]]]:
    """Per object ``(gt_id, category)``: its matches in frame order as ``(frame, track_id, is_switch)``."""
    m = events[events["kind"].isin(["match", "idsw"])]
    out: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    cols = [m[c].to_numpy() for c in ("gt_id", "category", "frame", "track_id")] + [(m["kind"] == "idsw").to_numpy()]
    for g, c, f, t, sw in zip(*cols):
        out.setdefault((int(g), int(c)), []).append((int(f), int(t), int(sw)))
    for v in out.values():
        v.sort()
    return out


def _next_id(res: np.ndarray) -> int:
    return int(max(res[:, 1].max() if len(res) else 0, 0)) + 1


def _relabel_identity(res: np.ndarray, events, switches: set[tuple[int, int, int]] | None) -> np.ndarray:
    """Join the fragments at the given switches ``(frame, gt_id, category)``; ``None``: one identity per object."""
    index = _row_index(res)
    next_id = _next_id(res)
    new_ids: dict[int, int] = {}  # row -> new id
    for (g, c), seq in sorted(matched_fragments(events).items()):
        # fragments: runs of one track id, in frame order; fragment k starts at seq[starts[k]]
        starts = [0] + [i for i in range(1, len(seq)) if seq[i][1] != seq[i - 1][1]]
        if switches is None:
            groups = [list(range(len(starts)))]
        else:
            groups, cur = [], [0]
            for k in range(1, len(starts)):
                f = seq[starts[k]][0]
                if (f, g, c) in switches:
                    cur.append(k)
                else:
                    groups.append(cur)
                    cur = [k]
            groups.append(cur)
            groups = [grp for grp in groups if len(grp) > 1]
        bounds = starts + [len(seq)]
        for grp in groups:
            for k in grp:
                for f, t, _ in seq[bounds[k]:bounds[k + 1]]:
                    row = index.get((f, t, c))
                    if row is None:
                        raise InputError(f"events: a match of track {t} at frame {f} (category {c}) has no result row")
                    new_ids[row] = next_id
            next_id += 1
    for row, tid in new_ids.items():
        res[row, 1] = tid
    return res


def one_identity_per_object(result_rows, events) -> np.ndarray:
    """``result_rows`` with every object's matched rows given one identity of its own (fresh ids; unmatched rows
    keep theirs): the evaluator then counts no ID switch and no identity transfer, with the same matches."""
    return _relabel_identity(_check(result_rows, events), events, None)


def _insert(res: np.ndarray, events, misses, index: dict[tuple[int, int, int], int], gone: set[int]
            ) -> np.ndarray:
    """Add the misses' ground-truth boxes; a miss's identity is the *current* id of the result row that matched
    its object last before it (else first after it): ``index`` maps the event log's (frame, track, category) to
    rows of ``res``, whose ids may have been relabelled since. ``gone``: rows about to be dropped."""
    frags = matched_fragments(events)
    occupied = {(int(r[0]), int(r[1])) for i, r in enumerate(res) if i not in gone}
    next_id = _next_id(res)
    fresh: dict[tuple[int, int], int] = {}
    add = []
    for e in misses.sort_values("frame", kind="stable").itertuples(index=False):
        f, obj = int(e.frame), (int(e.gt_id), int(e.category))
        seq = frags.get(obj, [])
        before = [(fr, t) for fr, t, _ in seq if fr < f]
        after = [(fr, t) for fr, t, _ in seq if fr > f]
        near = before[-1] if before else (after[0] if after else None)
        tid = -1 if near is None else int(res[index[(near[0], near[1], obj[1])], 1])
        if tid < 0 or (f, tid) in occupied:
            if obj not in fresh or (f, fresh[obj]) in occupied:
                fresh[obj] = next_id
                next_id += 1
            tid = fresh[obj]
        occupied.add((f, tid))
        add.append([f, tid, e.x1, e.y1, e.x2 - e.x1, e.y2 - e.y1, 1.0, e.category, -1, -1])
    if add:
        res = np.concatenate([res, np.asarray(add, dtype=np.float64).reshape(-1, 10)])  # (R + A, 10)
    return res


def repair_errors(result_rows, events, errors, use_pairs: bool = True) -> np.ndarray:
    """``result_rows`` (R, 10) of one sequence with the ``errors`` (rows of ``attribute_errors`` for that sequence,
    any subset) repaired as the module docstring says; ``events``: the event log the errors came from.

    ``use_pairs``: a false positive and a miss of one pair are repaired together (``relabel_class`` /
    ``move_box``) when both are in ``errors``; False (or a pair with one member given) drops the false positive
    and inserts the miss, each on its own. Rows come back sorted by (frame, id)."""
    res = _check(result_rows, events)
    if errors is None or len(errors) == 0:
        return res
    for col in ("kind", "frame", "track_id", "category", "gt_id", "repair", "pair"):
        if col not in errors.columns:
            raise InputError(f"errors: expected rows of mttjdt.eval.attribution.attribute_errors, missing {col!r}")
    fp = errors[errors["kind"] == "FP"]
    fn = errors[errors["kind"] == "FN"]
    pairs_fn: dict[int, object] = {}
    if use_pairs:
        for e in fn[fn["pair"] >= 0].itertuples(index=False):
            pairs_fn[int(e.pair)] = e
    index = _row_index(res)
    drop, paired = [], set()
    for e in fp.itertuples(index=False):
        row = index.get((int(e.frame), int(e.track_id), int(e.category)))
        if row is None:
            raise InputError(f"errors: a false positive of track {int(e.track_id)} at frame {int(e.frame)} has no "
                             "result row")
        m = pairs_fn.get(int(e.pair)) if e.pair >= 0 else None
        if m is None or e.repair not in ("relabel_class", "move_box"):
            drop.append(row)
            continue
        paired.add(int(e.pair))
        if e.repair == "relabel_class":
            res[row, 7] = m.category
        else:
            res[row, 2:6] = [m.x1, m.y1, m.x2 - m.x1, m.y2 - m.y1]  # xyxy -> xywh
    sw = errors[errors["kind"] == "IDSW"]
    if len(sw):
        res = _relabel_identity(res, events, set(zip(sw["frame"].astype(int), sw["gt_id"].astype(int),
                                                     sw["category"].astype(int))))
    alone = fn[~fn["pair"].isin(list(paired))] if paired else fn
    if len(alone):
        res = _insert(res, events, alone, index, set(drop))
    if drop:
        res = np.delete(res, drop, axis=0)
    return res[np.lexsort((res[:, 1], res[:, 0]))] if len(res) else res


def repair_all(gt_rows, result_rows, width: int | None, height: int | None, protocol: str = "visdrone",
               classes: str = "all", cfg=None, max_rounds: int = 4) -> np.ndarray:
    """Every error repaired: the misses and false positives (pairs first) until the evaluator finds none -- a
    repair can uncover another, e.g. an inserted box taking a match its neighbour had -- at most ``max_rounds``
    times, then :func:`one_identity_per_object`. Scored by the same protocol, the result has MOTA 1 and IDF1 1
    (``tests/eval/test_repair.py``)."""
    from mttjdt.eval.attribution import SequenceEvidence, attribute_errors
    from mttjdt.eval.events import event_log

    gt = np.asarray(gt_rows, dtype=np.float64).reshape(-1, 10)  # (M, 10)
    res = np.array(result_rows, dtype=np.float64, copy=True).reshape(-1, 10)  # (R, 10)
    for _ in range(max_rounds):
        log = event_log(gt, res, width, height, protocol, classes)
        if not log["kind"].isin(["miss", "fp"]).any():
            break
        errors = attribute_errors(log, SequenceEvidence(gt_rows=gt), cfg)
        res = repair_errors(res, log, errors[errors["kind"] != "IDSW"])
    return one_identity_per_object(res, event_log(gt, res, width, height, protocol, classes))
