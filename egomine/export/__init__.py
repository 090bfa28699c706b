"""Exports of shards to the layouts the public trainers' published loaders read (GAT, OOAL, LOCATE).

Every export writes ``export.json`` (format, sample ids, the train/test split, source shard hashes,
provenance, which files each sample became, file hashes), is deterministic (same samples, same
bytes, whatever order they arrive in), refuses to write over a different export unless
``overwrite=True``, and is a no-op when re-run identically.
"""

# Affordance classes of GAT's evaluation layout (['bg'] + AFF_LIST of Aff-Grasp's loader); index 0 is background.
AFFORDANCE_CLASSES: tuple[str, ...] = (
    "background", "grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick",
)

from egomine.export.common import ExportSummary  # noqa: E402  (submodules read AFFORDANCE_CLASSES)
from egomine.export.gat import export_gat  # noqa: E402
from egomine.export.locate import export_locate  # noqa: E402
from egomine.export.ooal import export_ooal  # noqa: E402
from egomine.export.split import Split, make_split  # noqa: E402

__all__ = ["AFFORDANCE_CLASSES", "ExportSummary", "Split", "export_gat", "export_locate", "export_ooal",
           "make_split"]
