"""Shards: samples in content-addressed MCAP files, their per-run index, and a torch dataset."""

from egomine.shards.index import SampleEntry, ShardEntry, ShardIndex, write_indexed_shards
from egomine.shards.mcap_io import ShardInfo, ShardReader, read_shard, write_shards
from egomine.shards.sample import Sample, decode_label_png, encode_sample, make_label_map

__all__ = [
    "Sample", "SampleEntry", "ShardEntry", "ShardIndex", "ShardInfo", "ShardReader", "decode_label_png",
    "encode_sample", "make_label_map", "read_shard", "write_indexed_shards", "write_shards",
]
