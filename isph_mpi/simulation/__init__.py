"""Running a case: the time step (:mod:`.solver`), the run with its output, checkpoints and
progress (:mod:`.run`), the gauges and probes read during the run (:mod:`.monitors`) and the
slides' motion and fluid force (:mod:`.slide`)."""
