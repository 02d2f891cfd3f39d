"""A robot outside the package, given by its folder's path (``--robot tests/data/toy_robot``)."""
