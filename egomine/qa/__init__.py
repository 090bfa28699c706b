"""Annotation QA: rerun recordings (recording), the HTML run report (report), review decisions (review);
their commands are in egomine.cli.qa. The recomputed quality evidence is in egomine.quality.evidence."""
