"""ARRL (paper Algorithm 1): a residual off-policy agent trained while a black-box optimiser tunes theta'."""
