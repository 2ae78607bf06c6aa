"""Object-centric change detection between a test capture and baselines (STF-Inspector).

Pipeline (STF-Inspector Sec. 2.3, Fig. 7), one module per step:

    capture.py    stop-and-capture recordings -> Capture records (depth, thermal on it, T/RH)
    segment.py    instance masks: imported (a dataset's mask files via io, anomap.detect) or
                  geometric
    associate.py  global alignment (FPFH + RANSAC / ICP), identities by reprojection, η (Eq. 4)
    features.py   kernels: percentile distance (Eq. 8), Hausdorff (Eq. 7), ΔT ring (Fig. 9), Eq. 5-6
    extract.py    orchestration: one sample against its baselines -> FeatureVector
    model.py      the MLP (two hidden layers of 32 ReLU, two sigmoid outputs; Sec. 2.3.1, 3)

study/ is the research reproduction in its own room (STF-Inspector's protocol): dataset.py (the
dataset yaml), evaluate.py (Tables 5-8), simdata.py (the simulated protocol). It is the only part
of the product that imports anomap.sim; the rest of change/ imports nothing from it (the
CLI's ``anomap change`` commands do).
change/dataset.py, evaluate.py and simdata.py are re-export shims for one release.
"""
