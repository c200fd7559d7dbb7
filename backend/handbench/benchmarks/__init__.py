"""Public benchmarks run through handbench's filters (BROAD)."""
