"""Thin the best-so-far traces of a bench_tuning.py --save file: keep about 200 log-spaced
evaluation counts plus 1500, 5000, 20000 and the last, so that the scores read off at those
budgets (the best so far at the last kept count <= b) are unchanged.

    python benchmarks/runs/tuning/thin.py IN.jsonl OUT.jsonl
"""
import json
import sys

import numpy as np

keep_b = (1500, 5000, 20000)
with open(sys.argv[1]) as fi, open(sys.argv[2], "w") as fo:
    for line in fi:
        r = json.loads(line)
        nf, best = np.asarray(r[5]["nfev"]), np.asarray(r[5]["best"])
        if len(nf) > 400:
            grid = np.unique(np.r_[np.geomspace(1, nf[-1], 200).astype(int), keep_b, nf[-1]])
            idx = np.unique(np.clip(np.searchsorted(nf, grid, side="right") - 1, 0, None))
            r[5] = {"nfev": nf[idx].tolist(), "best": best[idx].tolist()}
        fo.write(json.dumps(r) + "\n")
