"""Studies: sweeps (content-addressed stages, local or Dask or Slurm), their status."""
