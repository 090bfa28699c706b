"""What two stores must agree on (see egomine.bench_scale)."""

from egomine.bench_scale import store_state as snapshot
from egomine.bench_scale import write_manifest

__all__ = ["snapshot", "write_manifest"]
