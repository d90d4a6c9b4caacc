"""The paper's own numbers (Keawboontan & Thammawichai, IEEE Access 2023) as data — **not ours**.

* :data:`PAPER_TABLE2` — Table 2, the ablation study on the **VisDrone2019 validation set** (10-epoch models).
* :data:`PAPER_TABLE3` — Table 3, MTTJDT per sequence on **VisDrone2019 test-dev**, 10 object categories (50-epoch
  model).

They are printed beside this workbench's own tables for reference only: they were measured on real VisDrone video
with an ImageNet-initialised GPU-trained model, so they are not comparable in absolute value with a run on the
synthetic benchmark or with a short CPU budget. Rates are in percent, counts as integers, exactly as printed in
the paper (its "Rcnn"/"RcII" columns are recall, written ``Rcll`` here).

No torch import: this module is plain data plus two DataFrame helpers.
"""

from __future__ import annotations

import pandas as pd

__all__ = [
    "PAPER_SOURCE",
    "PAPER_TABLE2_LABEL",
    "PAPER_TABLE3_LABEL",
    "PAPER_TABLE2_COLUMNS",
    "PAPER_TABLE3_COLUMNS",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "RATE_METRICS",
    "COUNT_METRICS",
    "paper_table2",
    "paper_table3",
]

PAPER_SOURCE = "Keawboontan & Thammawichai, IEEE Access 2023 (MTTJDT)"
PAPER_TABLE2_LABEL = (
    f"Paper's Table 2 — {PAPER_SOURCE}, ablation on the VisDrone2019 validation set, 10-epoch models. "
    "The paper's numbers, not ours; for reference only."
)
PAPER_TABLE3_LABEL = (
    f"Paper's Table 3 — {PAPER_SOURCE}, MTTJDT on VisDrone2019 test-dev, 10 object categories. "
    "The paper's numbers, not ours; for reference only."
)

#: Metrics reported as rates (percent in the paper's tables, fractions in :mod:`mttjdt.eval`).
RATE_METRICS = ("MOTA", "MOTP", "IDF1", "Prcn", "Rcll", "IDP", "IDR", "HOTA")
#: Metrics reported as counts.
COUNT_METRICS = ("FN", "FP", "IDSW", "GT", "MT", "ML", "# objects")

#: Column order of Table 2 (the paper has no HOTA).
PAPER_TABLE2_COLUMNS = ("MOTA", "MOTP", "IDF1", "Prcn", "Rcll", "IDP", "IDR", "FN", "FP", "IDSW")

#: Table 2 rows: configuration -> metrics (rates in %, counts).
PAPER_TABLE2: dict[str, dict[str, float]] = {
    "BM": dict(MOTA=10.5, MOTP=69.7, IDF1=30.0, Prcn=60.7, Rcll=38.0, IDP=38.9, IDR=24.4,
               FN=70730, FP=28126, IDSW=3295),
    "BM+M1": dict(MOTA=24.6, MOTP=72.4, IDF1=35.2, Prcn=78.1, Rcll=36.9, IDP=54.9, IDR=25.9,
                  FN=72012, FP=11798, IDSW=2285),
    "BM+M1+M2": dict(MOTA=16.4, MOTP=70.9, IDF1=34.0, Prcn=66.2, Rcll=38.0, IDP=46.6, IDR=26.7,
                     FN=70768, FP=22107, IDSW=2531),
    "BM+M1+M3": dict(MOTA=24.9, MOTP=72.5, IDF1=35.7, Prcn=78.6, Rcll=36.9, IDP=56.0, IDR=26.3,
                     FN=72016, FP=11461, IDSW=2185),
    "BM+M1+M3+M4": dict(MOTA=25.1, MOTP=71.9, IDF1=42.3, Prcn=77.4, Rcll=36.3, IDP=66.2, IDR=31.1,
                        FN=72667, FP=12104, IDSW=698),
}

#: Column order of Table 3.
PAPER_TABLE3_COLUMNS = ("IDF1", "IDP", "IDR", "Rcll", "Prcn", "GT", "MT", "ML", "FP", "FN", "IDSW", "MOTA", "MOTP",
                        "# objects")

_T3 = [
    # sequence,            IDF1  IDP   IDR   Rcll  Prcn  GT   MT  ML   FP     FN     IDSW MOTA  MOTP  objects
    ("uav0000120_04775_v", 47.1, 68.8, 35.9, 43.9, 84.3, 329, 55, 159, 3482, 23916, 227, 35.3, 73.1, 42665),
    ("uav0000188_00000_v", 30.8, 67.3, 19.9, 22.2, 74.8, 132, 5, 90, 1434, 14954, 63, 14.4, 68.1, 19211),
    ("uav0000201_00000_v", 32.3, 52.4, 23.4, 35.1, 78.6, 88, 10, 39, 1949, 13300, 157, 24.8, 70.8, 20478),
    ("uav0000077_00720_v", 47.8, 69.2, 36.5, 48.3, 91.5, 90, 27, 25, 866, 9947, 89, 43.3, 77.9, 19244),
    ("uav0000088_00290_v", 20.5, 48.0, 13.0, 23.0, 84.8, 119, 3, 76, 901, 16884, 329, 17.4, 68.9, 21928),
    ("uav0000249_00001_v", 58.1, 63.7, 53.5, 69.3, 82.5, 173, 78, 52, 1251, 2612, 148, 52.8, 75.6, 8504),
    ("uav0000073_04464_v", 29.1, 66.3, 18.7, 22.3, 79.2, 161, 9, 105, 2013, 26688, 114, 16.1, 68.8, 34344),
    ("uav0000161_00000_v", 41.6, 68.9, 29.8, 35.2, 81.4, 193, 22, 97, 2555, 20538, 216, 26.4, 70.8, 31691),
    ("uav0000009_03358_v", 45.0, 55.8, 37.7, 59.8, 88.5, 118, 48, 32, 975, 5041, 339, 49.3, 73.9, 12531),
    ("uav0000119_02301_v", 55.3, 89.0, 40.1, 42.0, 93.3, 51, 13, 27, 178, 3430, 8, 38.9, 76.9, 5915),
    ("uav0000370_00001_v", 37.2, 79.3, 24.3, 27.6, 90.2, 25, 7, 10, 74, 1791, 6, 24.4, 73.8, 2475),
    ("uav0000073_00600_v", 36.3, 69.3, 24.6, 29.9, 84.2, 103, 16, 60, 803, 10038, 75, 23.7, 73.3, 14312),
    ("uav0000306_00230_v", 56.0, 77.6, 43.8, 49.8, 88.2, 124, 26, 44, 981, 7368, 78, 42.5, 74.0, 14666),
    ("uav0000249_02688_v", 51.5, 56.8, 47.1, 67.7, 81.6, 168, 74, 41, 1119, 2366, 192, 49.8, 75.2, 7322),
    ("uav0000297_00000_v", 54.5, 61.5, 49.0, 59.8, 75.0, 175, 66, 49, 1773, 3577, 208, 37.6, 76.1, 8903),
    ("uav0000355_00001_v", 48.0, 85.6, 33.4, 34.8, 89.2, 76, 27, 32, 598, 9284, 29, 30.4, 77.5, 14238),
    ("uav0000297_02761_v", 59.2, 52.5, 52.5, 60.3, 77.9, 168, 44, 42, 5024, 11647, 137, 42.8, 73.1, 29372),
    ("OVERALL", 43.6, 66.4, 32.4, 40.4, 82.7, 2293, 530, 980, 25976, 183381, 2415, 31.2, 73.2, 307799),
]

#: Table 3 rows: sequence (and "OVERALL") -> metrics (rates in %, counts).
PAPER_TABLE3: dict[str, dict[str, float]] = {
    row[0]: dict(zip(PAPER_TABLE3_COLUMNS, row[1:])) for row in _T3
}


def paper_table2() -> pd.DataFrame:
    """Table 2 as a DataFrame indexed by configuration (rates in %). ``df.attrs["label"]`` says whose it is."""
    df = pd.DataFrame.from_dict(PAPER_TABLE2, orient="index")[list(PAPER_TABLE2_COLUMNS)]
    df.index.name = "config"
    df.attrs["label"] = PAPER_TABLE2_LABEL
    return df


def paper_table3() -> pd.DataFrame:
    """Table 3 as a DataFrame indexed by sequence, last row "OVERALL" (rates in %)."""
    df = pd.DataFrame.from_dict(PAPER_TABLE3, orient="index")[list(PAPER_TABLE3_COLUMNS)]
    df.index.name = "sequence"
    df.attrs["label"] = PAPER_TABLE3_LABEL
    return df
