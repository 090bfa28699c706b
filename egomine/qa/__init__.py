"""Annotation QA: rerun recordings (recording), the HTML run report (report), review decisions (review),
recomputed quality evidence (evidence) and their CLI commands (cli)."""
