"""Versions: of the package (its one definition; hatch reads it from here), and of what the
results depend on, each moved by hand and only when its meaning changes.

``__version__`` follows semantic versioning and moves freely with releases (CHANGELOG.md).
It is provenance: written into every deck header, HDF5 file and sweep record, never part of
an identity, so a release or a refactor recomputes nothing.
"""

__version__ = "0.3.0"

IDENTITY_VERSION = "0.2.0"
"""The results format of a sweep's store entry, hashed into every store identity with the
entry's resolved scene. Bump it by hand when a run of the same scene would write outputs that
mean something else (a new series definition, a changed force law), never for a release or
a refactor. Frozen at the package version that introduced it, so that identities made before
stay valid (tests/data/identities.txt)."""

ESTIMATOR_VERSION = "2"
"""The estimators' version (``lmpflow.post.jamming`` and ``lmpflow.post.summary``), the key
of every cached estimator row of the rate ladder (``ladder_row*.json``, the ``estimators``
column of ``benchmarks/convergence/ladder.csv``). Bump it by hand when an estimate of the
same series changes; a moved function or a renamed variable does not."""
