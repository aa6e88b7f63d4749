"""Worlds: the ground truth at 0.5 m (:mod:`.world`), its generator (:mod:`.generate`), DEM
import (:mod:`.dem`), the aerial image (:mod:`.aerial`) and annotated maps made into worlds
(:mod:`.realize`)."""
