"""The paper's experiments (section IV) as one sweep: the grid of methods (:mod:`.grid`), its
runner on a local pool or a Ray cluster (:mod:`.runner`), the figures and headline table
(:mod:`.report`) and the real-robot tables on a held-out profile (:mod:`.sim2real`)."""
