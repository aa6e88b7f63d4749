"""Demonstrations: track records and their files (:mod:`.tracks`), GPS tracks in GPX
(:mod:`.gpx`) and the synthetic expert (:mod:`.expert`)."""
