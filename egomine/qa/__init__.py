"""Annotation QA: rerun recordings (recording), the HTML run report (report), review decisions (review)
and their CLI commands (cli). The recomputed quality evidence is in egomine.quality.evidence."""
