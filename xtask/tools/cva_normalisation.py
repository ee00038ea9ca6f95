"""Why Table 4.1/4.2's magnitudes and the a_x/a_y order differ from the thesis' (docs/reproduce.md).

The Conflict Value Algorithm of concord-conflict (c_ij = |a_i - a_j| exp(-delta_ij^2 / (2 sigma^2)),
delta the RMS distance of min-max normalised states), written out in plain Python on a CSV of
demonstrations, with the actions normalised two ways: by the data's own min and max (Concord's
and, by its text, the thesis' choice) and by the action space [-1, 1]. Prints the matrix mean and
the maximum per action column at sigma 0.1 (the thesis' value) and 0.05.

    python3 xtask/tools/cva_normalisation.py fixtures/obstacle2d_demos.csv

No dependencies; about 30 s for 1,027 rows. The data-normalised figures equal
`concord conflict --sigma S FILE` (checked: 0.0168 / 0.02251 at sigma 0.1).
"""

import csv
import math
import sys


def unit(column, bounds=None):
    low, high = bounds if bounds else (min(column), max(column))
    return [(v - low) / (high - low) for v in column]


def mean_and_max(states, actions, sigma):
    n = len(states)
    total, largest = 0.0, 0.0
    for i in range(n):
        xi, yi = states[i]
        for j in range(n):
            d2 = ((xi - states[j][0]) ** 2 + (yi - states[j][1]) ** 2) / 2
            c = abs(actions[i] - actions[j]) * math.exp(-d2 / (2 * sigma * sigma))
            total += c
            largest = max(largest, c)
    return round(total / (n * n), 5), round(largest, 5)


def main(path):
    rows = list(csv.DictReader(open(path, newline="")))
    states = list(zip(unit([float(r["x"]) for r in rows]), unit([float(r["y"]) for r in rows])))
    for sigma in (0.1, 0.05):
        for label, bounds in (("data min-max", None), ("action space [-1, 1]", (-1.0, 1.0))):
            figures = [
                mean_and_max(states, unit([float(r[name]) for r in rows], bounds), sigma)
                for name in ("a_x", "a_y")
            ]
            print(f"sigma {sigma}, {label}: a_x mean/max {figures[0]}, a_y mean/max {figures[1]}")


if __name__ == "__main__":
    main(sys.argv[1])
