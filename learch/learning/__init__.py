"""Learning: Levenberg–Marquardt (:mod:`.lm`), regressors (:mod:`.regressors`), cost models
(:mod:`.costmodel`), LEARCH (:mod:`.train`) and training checkpoints (:mod:`.checkpoint`)."""
