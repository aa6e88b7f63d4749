"""Evaluation: path metrics (:mod:`.metrics`), scoring a cost model on held-out demonstrations
(:mod:`.evaluate`) and the paper-style figures (:mod:`.figures`)."""
