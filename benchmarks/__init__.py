"""Benchmarks: plain scripts that measure speed and memory and print a table (not tests)."""
