"""Demonstrations: track records and their files (:mod:`.tracks`) and the synthetic expert
(:mod:`.expert`)."""
