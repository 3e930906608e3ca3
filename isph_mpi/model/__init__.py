"""Building a case: the case file's schema and checks (:mod:`.case`), the walls, water and slide
particles (:mod:`.geometry`), the initial solitary wave (:mod:`.wave`) and the size of a run from
the geometry alone (:mod:`.memory`)."""
