"""The names shared across the project, defined once and free of dependencies.

Library modules, the CLI's option choices and the experiment driver all read these tuples, so
``roughnav --help`` lists them without importing torch or numba.

>>> "geometric" in FEATURE_SPACES and "exponentiated" in RULES
True
"""

__all__ = [
    "ACTIVATIONS",
    "FEATURE_SOURCES",
    "FEATURE_SPACES",
    "FEEDBACK",
    "METHODS",
    "REGRESSORS",
    "RULES",
    "SLOPE_SCALE",
    "SLOPE_SCALES",
    "TRUTHS",
    "WORLD_KINDS",
]

FEATURE_SPACES = ("hybrid", "geometric5", "geometric")
"""Feature spaces of :func:`learch.terrain.features.compute_features`."""

FEATURE_SOURCES = ("annotated", "sensed")
"""Where an experiment's per-cell entities come from: the annotator reading the ground truth
(:func:`learch.terrain.annotate.annotate`), or a sensor's returns coded by
:func:`learch.terrain.sensed.annotate_cloud` (in the demo: an aerial LiDAR survey in MuJoCo)."""

RULES = ("paper", "exponentiated")
"""The LEARCH update rules of :class:`learch.learning.costmodel.CostModel`."""

METHODS = ("learch", "maxent")
"""Learners of a cost model: LEARCH (docs/formulation.md §2, :mod:`learch.learning.train`) and
deep maximum-entropy IRL (§8, :mod:`learch.learning.maxent`)."""

REGRESSORS = ("mlp-lm", "mlp-adam", "linear")
"""Regressors of :func:`learch.learning.regressors.make_regressor`."""

WORLD_KINDS = ("flat", "slopes", "rubble", "vegetation", "mixed")
"""World presets of :func:`learch.world.generate.generate_world`."""

ACTIVATIONS = ("tanh", "logistic")
"""Hidden-unit nonlinearities of :class:`learch.learning.regressors.MLPRegressor`."""

TRUTHS = ("calibrated", "calibrated-footprint", "calibrated-fine", "handset")
"""The hidden true costs of :mod:`learch.terrain.truecost`: measured in physics (the default);
the same with hazards grown by the robot's footprint instead of a whole block of samples
(``CalibratedTruth(inflation="footprint")``); the same with rocks read from the solids the robot
drives against and vegetation by how far the robot crawls (``CalibratedTruth(rocks="mesh",
vegetation="crawl")``); or the hand-set formula that earlier results were made with."""

FEEDBACK = ("off", "on")
"""Physics feedback in training (docs/formulation.md §6): without it, LEARCH learns from the
demonstrations alone."""

SLOPE_SCALES = ("robot", "cell")
"""How the annotator codes a cell's slope steepness (:func:`learch.terrain.annotate.annotate`):
``robot``, the steepest 0.5 m-sample slope in the cell, what the robot meets (a ravine wall is
steep even where the cell's mean ground is level); ``cell``, the best-fit plane of the whole
cell, the coding of earlier results."""

SLOPE_SCALE = "robot"
"""The default of :data:`SLOPE_SCALES` everywhere: the annotator, training and experiments."""
