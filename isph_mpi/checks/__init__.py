"""Checking the code: the validation against measured data (:mod:`.validate`), the benchmark
(:mod:`.bench`), the independent linear potential-flow reference (:mod:`.potential_flow`) and the
comparison of series with records (:mod:`.analysis`)."""
