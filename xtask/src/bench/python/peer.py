"""The Python a user would write for `concord clean`'s heavy steps, timed on the same CSV.

Run by `cargo xtask bench pipeline` when CONCORD_BENCH_PYTHON names an interpreter with
numpy and scikit-learn; prints one JSON object. Steps:

- numpy CVA: the exact per-point maximum conflict (docs/conflict.md: min-max normalised
  columns, RMS state distance, sigma 0.1, per action dimension), in row blocks of 256
  (O(M^2 (N + K)) work, O(256 M N) memory). Above CVA_MAX_ROWS rows it runs on the first
  CVA_MAX_ROWS rows and reports that count; the figure for all rows is then
  `seconds * (rows / cva_rows)^2`, reported as an extrapolation, not a measurement.
- scikit-learn: the mean nearest-neighbour distance of the normalised states
  (NearestNeighbors, kd-tree) and DBSCAN over the first DBSCAN_MAX_ROWS of them at
  eps = 6 x that distance, min_samples 3 (Concord's defaults; Concord clusters only the
  selected rows, so this is more work than Concord's DBSCAN does in `clean`; the bench
  times Concord's DBSCAN on the same rows).
- PyTorch split network: not run here (a PyTorch wheel from the package index pulls
  gigabytes of CUDA libraries); reported as skipped.
"""

import json
import sys
import time

import numpy as np
from sklearn.cluster import DBSCAN
from sklearn.neighbors import NearestNeighbors

CVA_MAX_ROWS = 10_000
DBSCAN_MAX_ROWS = 300_000
SIGMA = 0.1
BLOCK = 256


def load(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    actions = [i for i, n in enumerate(header) if n.startswith("a_") or n.startswith("action")]
    skip = {i for i, n in enumerate(header) if n in ("trajectory", "step", "episode", "t")}
    states = [i for i in range(len(header)) if i not in skip and i not in actions]
    return table[:, states], table[:, actions]


def minmax(m):
    lo, hi = m.min(axis=0), m.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    return np.where(hi > lo, (m - lo) / span, 0.0)


def cva_point_max(x, y):
    n_state = x.shape[1]
    out = np.zeros_like(y)
    for start in range(0, len(x), BLOCK):
        xb, yb = x[start:start + BLOCK], y[start:start + BLOCK]
        d2 = ((xb[:, None, :] - x[None, :, :]) ** 2).sum(axis=2) / n_state
        w = np.exp(-d2 / (2 * SIGMA * SIGMA))
        idx = np.arange(start, start + len(xb))
        w[np.arange(len(xb)), idx] = 0.0
        for k in range(y.shape[1]):
            c = np.abs(yb[:, k:k + 1] - y[None, :, k]) * w
            out[start:start + BLOCK, k] = c.max(axis=1)
    return out


def main():
    t0 = time.perf_counter()
    states, actions = load(sys.argv[1])
    load_s = time.perf_counter() - t0
    x, y = minmax(states), minmax(actions)
    rows = len(x)
    m = min(rows, CVA_MAX_ROWS)
    t0 = time.perf_counter()
    cva_point_max(x[:m], y[:m])
    cva_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    dist, _ = NearestNeighbors(n_neighbors=2).fit(x).kneighbors(x)
    mean_nn = float(dist[:, 1].mean())
    nn_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    k = min(rows, DBSCAN_MAX_ROWS)
    labels = DBSCAN(eps=6 * mean_nn, min_samples=3).fit(x[:k]).labels_
    dbscan_s = time.perf_counter() - t0
    print(json.dumps({
        "numpy": np.__version__,
        "scikit_learn": __import__("sklearn").__version__,
        "load_seconds": load_s,
        "numpy_cva_rows": m,
        "numpy_cva_seconds": cva_s,
        "numpy_cva_all_rows_extrapolated_seconds": cva_s * (rows / m) ** 2,
        "sklearn_mean_nn_seconds": nn_s,
        "sklearn_mean_nn": mean_nn,
        "sklearn_dbscan_rows": k,
        "sklearn_dbscan_seconds": dbscan_s,
        "sklearn_dbscan_clusters": int(labels.max() + 1),
        "pytorch_split_network": "skipped: no PyTorch (its package-index wheel pulls gigabytes of CUDA libraries)",
    }))


if __name__ == "__main__":
    main()
