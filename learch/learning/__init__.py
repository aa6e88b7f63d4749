"""Learning: Levenberg–Marquardt (:mod:`.lm`), regressors (:mod:`.regressors`), cost models
(:mod:`.costmodel`), LEARCH (:mod:`.train`), training checkpoints (:mod:`.checkpoint`) and deep
maximum-entropy IRL (:mod:`.maxent`)."""
