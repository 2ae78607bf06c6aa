"""The research reproduction of the plenum seed: STF-Inspector's protocol, its own room.

    dataset.py    the dataset yaml (baselines, samples with their labels, the train/test split)
    evaluate.py   the paper's Tables 5-8: precision/recall/F1, TP/FP/TN/FN rates, variants and
                  the ablation; training and evaluating a dataset's models
    simdata.py    the simulated protocol (``anomap change dataset``): baselines and the
                  00/10/01/11 samples from the simulator
    transfer.py   where it loses without truth masks: segmentation, association, feature
                  separability and P/R/F1, truth masks vs the geometric segmenter, per variant
                  (bench/bench_change_transfer.py)

The only part of the product that imports :mod:`anomap.sim` (tests/change/study/
test_layering.py). The product (capture, segment, associate, features, extract, model, sitemap,
inspect's baseline step, history) imports nothing from here; the CLI's ``anomap change``
commands do.
"""
