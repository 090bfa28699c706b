"""correspond backends: see egomine.backends.base for the interface."""
