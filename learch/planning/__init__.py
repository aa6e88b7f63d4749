"""Planning: the 8-connected grid planner (:mod:`.planner`, compiled kernels in
:mod:`._kernels`) and the conversions between paths and cells (:mod:`.paths`)."""
