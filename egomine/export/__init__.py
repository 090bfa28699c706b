"""Exports of shards to the layouts the public trainers' published loaders read (GAT, OOAL, LOCATE).

Every export writes ``export.json`` (format, sample ids, the train/test split, source shard hashes,
provenance, which files each sample became, file hashes), is deterministic (same samples, same
bytes, whatever order they arrive in), refuses to write over a different export unless
``overwrite=True``, and is a no-op when re-run identically.
"""

from egomine.export.common import ExportSummary
from egomine.export.gat import AFFORDANCE_CLASSES, export_gat
from egomine.export.locate import export_locate
from egomine.export.ooal import export_ooal
from egomine.export.split import Split, make_split

__all__ = ["AFFORDANCE_CLASSES", "ExportSummary", "Split", "export_gat", "export_locate", "export_ooal",
           "make_split"]
