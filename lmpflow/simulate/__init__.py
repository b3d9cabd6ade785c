"""Simulate: resolve the inputs (engine, plugin, volumes), drive LAMMPS in chunks, observe it."""
