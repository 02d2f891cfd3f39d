"""Controllers: the bipedal base controller pi_theta' and its gaits; convex MPC (quadruped, ``mpc/``)."""
