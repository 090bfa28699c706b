"""Helpers for tests and benchmarks: randomly initialised model folders (random_models)."""
