"""Recordings: rerun files of a run (:mod:`.recording`, the only module that imports rerun) and
the numpy arrays behind them (:mod:`._arrays`)."""
