"""The runs behind the results: each trains and/or evaluates, resumably, and records the outcome."""
