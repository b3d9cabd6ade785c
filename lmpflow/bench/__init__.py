"""Benchmarks for BENCHMARKS.md: stability, speed, rate ladder, accuracy front."""
