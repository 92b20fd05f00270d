"""Documents generated from the records in benchmarks/results/."""
