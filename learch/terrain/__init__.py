"""Terrain: per-cell statistics (:mod:`.cells`), annotations (:mod:`.annotate`), annotated
maps read from grids, painted layers and polygons (:mod:`.annotation_io`), the hybrid and
geometric feature spaces (:mod:`.features`) and the hidden true cost (:mod:`.truecost`)."""
