"""Describe: the validated scene (config), presets, the physics it implies, particles."""
