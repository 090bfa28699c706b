"""What two stores must agree on (see egomine.bench.scale)."""

from egomine.bench.scale import store_state as snapshot
from egomine.bench.scale import write_manifest

__all__ = ["snapshot", "write_manifest"]
