"""The Mini Cheetah with low-friction stick tips (PTFE): the Mini Cheetah's parameter set and
controllers but for the sticks' friction on the floor (``params.py``; docs/robots.md)."""
