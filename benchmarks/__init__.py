"""Benchmarks and diagnostics of rlpomcp: measurements about the product, kept out of the library."""
