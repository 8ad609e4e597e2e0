"""The paper's results for the shimmy model (Tables 4 and 5), transcribed as printed.

Each entry is ``indicator -> (integrated Lagrangian, Lagrangian, printed error)``, the error as
a fraction (``0.2401`` for "24.01%"). Units as in the tables: BA m/s², SWS m, DTL kN, θ rad,
BRAA rad/s². All four cases of Table 5 are in the text, case 4 included.

The absolute values cannot be reproduced from the text alone (docs/paper.md §4: the pulse length,
the roll inertia, the initial shimmy, the road normalisation and the indicator definitions are
not given); the tables are kept for comparison of orders of magnitude and trends.
"""

from __future__ import annotations

_ORDER = ("BA", "SWS_L", "SWS_R", "DTL_L", "DTL_R", "theta1", "theta2", "theta3", "BRAA")


def _rows(values):
    return dict(zip(_ORDER, values, strict=True))


#: Table 4: PTP values under the pulse of eq 79 (v = 10 m/s), by load case.
TABLE4 = {
    "none": _rows([(9.4783, 11.7546, 0.2401), (0.078, 0.0691, 0.1139),
                   (0.0781, 0.0692, 0.1133), (3.5971, 3.3392, 0.0717),
                   (3.3586, 3.1106, 0.0739), (0.0509, 0.0478, 0.0607),
                   (0.0497, 0.0466, 0.0619), (0.0277, 0.0259, 0.0637),
                   (0.1608, 0.1424, 0.1148)]),
    "half": _rows([(8.1265, 10.1024, 0.2431), (0.089, 0.0787, 0.1165),
                   (0.0893, 0.0789, 0.1160), (3.8765, 3.6027, 0.0706),
                   (3.6253, 3.3611, 0.0729), (0.0548, 0.0511, 0.0683),
                   (0.0537, 0.05, 0.0686), (0.0299, 0.0278, 0.0683),
                   (0.1884, 0.1656, 0.1211)]),
    "full": _rows([(7.0558, 8.7876, 0.2454), (0.0965, 0.0851, 0.1175),
                   (0.0968, 0.0855, 0.1171), (4.0503, 3.768, 0.0697),
                   (3.7962, 3.523, 0.0719), (0.0623, 0.057, 0.0855),
                   (0.0611, 0.0559, 0.0857), (0.0341, 0.0312, 0.0861),
                   (0.2184, 0.1912, 0.1246)]),
}

#: Conditions of the four random-road cases of Table 5 (Section 6.3).
TABLE5_CASES = {
    1: {"road_class": "A", "v": 30.0, "load": "none"},
    2: {"road_class": "B", "v": 20.0, "load": "none"},
    3: {"road_class": "B", "v": 30.0, "load": "none"},
    4: {"road_class": "B", "v": 30.0, "load": "full"},
}

#: Table 5: RMS values under the random road of eq 80, by case (see :data:`TABLE5_CASES`).
TABLE5 = {
    1: _rows([(0.4655, 0.5137, 0.1035), (0.0039, 0.0035, 0.0885),
              (0.0027, 0.0024, 0.0989), (0.2577, 0.2444, 0.0516),
              (0.2005, 0.1901, 0.0517), (0.0054, 0.0047, 0.1353),
              (0.0052, 0.0045, 0.1222), (0.0029, 0.0025, 0.1306),
              (0.2258, 0.1964, 0.1302)]),
    2: _rows([(0.7616, 0.8431, 0.1071), (0.0066, 0.0059, 0.1095),
              (0.0046, 0.004, 0.1313), (0.418, 0.396, 0.0527),
              (0.3234, 0.3059, 0.0544), (0.0087, 0.0075, 0.1372),
              (0.0083, 0.0071, 0.1363), (0.0046, 0.004, 0.1339),
              (0.3727, 0.3234, 0.1323)]),
    3: _rows([(0.9309, 1.0315, 0.1081), (0.0078, 0.0068, 0.1218),
              (0.0054, 0.0046, 0.1494), (0.5092, 0.4821, 0.0532),
              (0.3938, 0.3719, 0.0555), (0.0106, 0.0091, 0.1389),
              (0.0101, 0.0087, 0.1405), (0.0056, 0.0048, 0.1359),
              (0.4513, 0.3901, 0.1357)]),
    4: _rows([(0.5912, 0.6566, 0.1106), (0.0096, 0.0082, 0.1518),
              (0.0065, 0.0054, 0.1723), (0.503, 0.475, 0.0556),
              (0.3877, 0.3646, 0.0595), (0.0131, 0.012, 0.0816),
              (0.0129, 0.0111, 0.1355), (0.0073, 0.0068, 0.0702),
              (0.4516, 0.3897, 0.1371)]),
}


def printed_error_range(table) -> list[float]:
    """``[smallest, largest]`` printed error of a transcribed table (:data:`TABLE4` or
    :data:`TABLE5`) over all its cases and indicators, as fractions.

    Computed from the tables rather than taken from the text: the text of Section 6.3 gives
    6.07-24.54 % for Table 4 and 5.17-17.23 % for Table 5, but Table 5 itself prints 5.16 %
    (DTL_L, case 1) as its smallest error.
    """
    errors = [entry[2] for case in table.values() for entry in case.values()]
    return [min(errors), max(errors)]
