"""Render: a scene and its resolved inputs to the LAMMPS deck (pure), from inputs/templates."""
