"""Files: the run and sweep folders (names, state, locks), HDF5 store, dumps, exported tables."""
