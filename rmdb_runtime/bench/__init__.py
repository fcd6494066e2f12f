"""Benchmarks behind `rmdb bench ...`: each returns a JSON-able dict; never timed assertions."""
