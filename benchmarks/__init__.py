"""Measured figures (speed, quality): `make bench`. Slower than the tests; never timed tests."""
