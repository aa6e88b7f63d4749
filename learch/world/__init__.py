"""Worlds: the ground truth at 0.5 m (:mod:`.world`), its generator (:mod:`.generate`), DEM
import (:mod:`.dem`, GeoTIFFs with their CRS through :mod:`.geotiff`), the aerial image
(:mod:`.aerial`: a world's stored one, or a render), annotated maps made into worlds
(:mod:`.realize`) and the rocks' solids, shared with the MuJoCo scene (:mod:`.rocks`)."""
