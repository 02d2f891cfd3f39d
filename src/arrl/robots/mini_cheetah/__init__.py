"""The MIT Mini Cheetah (the paper's robot): ``params.py`` its parameter set, ``robot.py`` its
controllers' settings, ``theta/`` its shipped theta' files (docs/robots.md)."""
