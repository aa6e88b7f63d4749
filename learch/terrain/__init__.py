"""Terrain: per-cell statistics (:mod:`.cells`), annotations (:mod:`.annotate`), the hybrid and
geometric feature spaces (:mod:`.features`) and the hidden true cost (:mod:`.truecost`)."""
