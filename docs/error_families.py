"""Makes docs/error_families.png: ground-truth normal maps of factory samples beside what each
family of estimated-normal errors (``warpgarment.synth.corrupt.ERRORS``) makes of them: the
``estimator`` family D trains on today, two draws of the ``wide`` family and the held-out
``other`` one.

    python docs/error_families.py DATASET_DIR [SAMPLE_ID ...]
"""

import sys
from pathlib import Path

import numpy as np
from corrupt_normals import normal_sheet

from warpgarment.synth.corrupt import estimated_normals

COLUMNS = (("ground truth", None, 0), ("estimator", "estimator", 0), ("wide", "wide", 0),
           ("wide, another draw", "wide", 1), ("other (held out)", "other", 0))


def main(folder, ids):
    def family(errors, seed):
        if errors is None:
            return lambda n, m: (n, m)
        return lambda n, m: estimated_normals(n, m, np.random.default_rng(seed), errors=errors)

    normal_sheet(folder, ids, [(label, family(e, k)) for label, e, k in COLUMNS],
                 Path(__file__).with_name("error_families.png"))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
