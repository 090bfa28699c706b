"""Exports of shards to the layouts the public trainers read (GAT, OOAL, LOCATE).

Every export writes ``export.json`` (format, sample ids, source shard hashes, provenance, file
hashes), is deterministic (same samples, same bytes, whatever order they arrive in), refuses to
write over a different export unless ``overwrite=True``, and is a no-op when re-run identically.
"""

# Affordance classes of the evaluation layout (AED) and of the OOAL maps; index 0 is background.
AFFORDANCE_CLASSES: tuple[str, ...] = (
    "background", "grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick",
)

from egomine.export.common import ExportSummary  # noqa: E402  (submodules read AFFORDANCE_CLASSES)
from egomine.export.gat import export_gat  # noqa: E402
from egomine.export.locate import export_locate  # noqa: E402
from egomine.export.ooal import export_ooal  # noqa: E402

__all__ = ["AFFORDANCE_CLASSES", "ExportSummary", "export_gat", "export_locate", "export_ooal"]
