"""Developer tools that read the code itself (no egomine module is imported)."""
