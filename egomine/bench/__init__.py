"""``egomine bench`` / ``make bench``: accuracy against synthetic ground truth, and speed.

For each preset it generates a synthetic dataset, mines it with the default configuration and
with the anchor configuration of the public release (SIFT, ratio 0.7, RANSAC at 4 px, the first
matching frame, no cross-checks) and with pycolmap's LO-RANSAC, and prints one table per preset.
Beside the per-interaction numbers it scores every shard sample as a trainer reads it (label map
un-cropped, compared with the truth at the sample's own frame; egomine.bench.evaluate). ``--quick`` (4
videos x 3 interactions, default configuration only, data and stores under ``<out>/quick``) is for
fast iteration. Generated data is reused while ``<out>/data-<preset>`` exists: delete it after
changing the generator. Results also go to
``bench-results/bench.json`` (with one row per shard sample) and ``bench-results/bench.md``.
"""

# Modules: ``configs`` (the mined configurations and the benchmark's manifest), ``evaluate`` (the
# ground-truth judge of a store), ``accuracy``, ``backends``, ``grasp_video`` and ``scale`` (the
# benchmark's parts), ``suite`` (all parts in order, written to bench-results), ``quality_fit``
# (fits egomine/data/quality_calibration.json), ``tables`` (markdown tables). Nothing outside this
# package and egomine.cli imports it: the library does not depend on its own benchmark.
