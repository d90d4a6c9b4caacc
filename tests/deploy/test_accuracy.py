"""The int8 accuracy record's statistics (mttjdt/deploy/accuracy.py): the pooled MOTA loss and its jackknife error
over sequences, against values computed by hand. The record made by tracking a split is tested with OpenVINO in
its own process (tests/deploy/openvino_cases.py)."""

from __future__ import annotations

import math

import pytest

from mttjdt.deploy.accuracy import jackknife_mota_loss
from mttjdt.errors import InputError


def test_pooled_loss_and_its_jackknife_error_by_hand():
    seqs = {"a": {"num_objects": 100, "errors_fp32": 50, "errors_int8": 52},
            "b": {"num_objects": 200, "errors_fp32": 80, "errors_int8": 80},
            "c": {"num_objects": 100, "errors_fp32": 40, "errors_int8": 46}}
    loss, se = jackknife_mota_loss(seqs)
    assert loss == pytest.approx(8 / 400)  # (2 + 0 + 6) extra errors over 400 GT boxes
    # leave one out: without a 6/300, without b 8/200, without c 2/300; mean 1/45
    left = [6 / 300, 8 / 200, 2 / 300]
    by_hand = math.sqrt(2 / 3 * sum((x - 1 / 45) ** 2 for x in left))
    assert by_hand == pytest.approx(0.019373, abs=1e-6)
    assert se == pytest.approx(by_hand, rel=1e-12)


def test_equal_sequences_have_no_spread_and_one_sequence_has_no_error():
    same = {n: {"num_objects": 50, "errors_fp32": 10, "errors_int8": 11} for n in "abcd"}
    assert jackknife_mota_loss(same) == pytest.approx((0.02, 0.0))
    loss, se = jackknife_mota_loss({"a": {"num_objects": 50, "errors_fp32": 10, "errors_int8": 9}})
    assert loss == pytest.approx(-0.02) and math.isnan(se)  # int8 better: a negative loss


def test_degenerate_inputs_are_refused():
    with pytest.raises(InputError, match="at least one sequence"):
        jackknife_mota_loss({})
    with pytest.raises(InputError, match="ground-truth boxes"):
        jackknife_mota_loss({"a": {"num_objects": 0, "errors_fp32": 0, "errors_int8": 0}})


def test_a_sequence_holding_every_gt_box_leaves_no_error_to_estimate():
    seqs = {"a": {"num_objects": 40, "errors_fp32": 4, "errors_int8": 6},
            "b": {"num_objects": 0, "errors_fp32": 3, "errors_int8": 3}}  # false positives only
    loss, se = jackknife_mota_loss(seqs)
    assert loss == pytest.approx(2 / 40) and math.isnan(se)
