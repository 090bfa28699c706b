"""depth backends: see egomine.backends.base for the interface."""
