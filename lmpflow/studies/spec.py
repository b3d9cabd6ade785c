"""A sweep's declaration, validated: the TOML of ``inputs/sweeps`` (or a user's) as a model.

``name``, ``base`` (a shipped config or a path, relative to the sweep file), ``set``
(overrides for every run), ``mode`` (``product`` or ``zip`` of the ``axes``), ``axes`` (key ->
values), ``reuse_prepared`` (keys that do not change the prepare stages), ``execution`` (how
the jobs run) and ``description``. An unknown key, a value out of range or of the wrong type
is a :class:`~lmpflow.errors.ConfigError` naming the key, the value and what is allowed,
before any work (:func:`lmpflow.studies.sweep.expand` turns a spec into jobs).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from lmpflow.errors import ConfigError
from lmpflow.io import runstate
from lmpflow.model.config import typed


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class Execution(_Strict):
    """How a sweep's jobs run: on this machine (threads, each job its own process) or on a
    Dask cluster (``address`` of a running scheduler, or a dask-jobqueue ``jobqueue``)."""

    scheduler: Literal["local", "dask"] = "local"
    workers: int | None = Field(None, ge=1, le=10**5, description="jobs at a time; default: "
                                "this machine's cores // ranks")
    ranks: int = Field(1, ge=1, le=10**5, description="MPI ranks per job")
    watchdog: float | None = Field(None, description="seconds a job's run may go without "
                                   "progress before it is ended (0 = off)")
    address: str | None = Field(None, min_length=1, description="a Dask scheduler's address")
    jobqueue: dict[str, Any] | None = Field(None, description="dask_jobqueue cluster keys "
                                            "(kind = 'slurm' or 'pbs', jobs = N, the rest "
                                            "passed to the cluster class)")
    slurm: dict[str, Any] | None = Field(None, description="sbatch options of --submit slurm "
                                         "(checked by lmpflow.studies.slurm.options)")

    @field_validator("watchdog", mode="before")
    @classmethod
    def _watchdog(cls, v: Any) -> Any:
        why = None if v is None else runstate.watchdog_problem(v)
        if why:
            raise ValueError(why)
        return float(v) if isinstance(v, int) and not isinstance(v, bool) else v

    @field_validator("jobqueue")
    @classmethod
    def _jobqueue(cls, v: dict[str, Any] | None) -> dict[str, Any] | None:
        if v is None:
            return v
        kind = v.get("kind", "slurm")
        if not (isinstance(kind, str) and kind.lower() in ("slurm", "pbs")):
            raise ValueError(f"kind = {kind!r}: allowed 'slurm' or 'pbs'")
        jobs = v.get("jobs", 1)
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f"jobs = {jobs!r}: allowed an integer >= 1 (cluster jobs)")
        allowed = jobqueue_keys(kind.lower())
        for key in v:
            if key not in allowed:
                near = [k for k in sorted(allowed) if k[:2] == str(key)[:2]]
                raise ValueError(f"{key} = {v[key]!r}: not a key dask-jobqueue's "
                                 f"{kind.upper()}Cluster takes"
                                 + (f" (did you mean {' or '.join(near)}?)" if near else "")
                                 + f"; allowed: {', '.join(sorted(allowed))}")
        return v

    def resolved(self, cores: int) -> dict[str, Any]:
        """The execution as the sweep record keeps it: ``workers`` filled in (``cores //
        ranks``, at least 1), unset keys left out."""
        out = self.model_dump(exclude_none=True)
        out.setdefault("workers", max(1, cores // self.ranks))
        return out


class SweepSpec(_Strict):
    """A sweep declaration (see module doc); ``folder`` is where its file lives."""

    name: str = Field("sweep", pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,79}$")
    description: str = ""
    base: str = Field("default", min_length=1)
    set: Any = Field(default_factory=list, description="overrides for every run: KEY=VALUE "
                     "strings, (key, value) pairs or a {key: value} table")
    mode: Literal["product", "zip"] = "product"
    axes: dict[str, Any] = Field(default_factory=dict)
    reuse_prepared: list[str] = Field(default_factory=list)
    execution: Execution = Field(default_factory=Execution)
    folder: str = "."
    """Where the sweep file lives: a relative ``base`` path is read from there."""

    @field_validator("set")
    @classmethod
    def _overrides(cls, v: Any) -> Any:
        try:
            typed(v)
        except ConfigError as err:
            raise ValueError(str(err)) from None
        return v

    @field_validator("axes")
    @classmethod
    def _values(cls, axes: dict[str, Any]) -> dict[str, Any]:
        for k, v in axes.items():
            if isinstance(v, list) and not v:
                raise ValueError(f"axes.{k} = []: an axis needs at least one value (a sweep "
                                 "of it would have no job)")
        return axes

    @field_validator("reuse_prepared")
    @classmethod
    def _not_stages(cls, keys: list[str]) -> list[str]:
        for k in keys:
            if k.startswith("stages."):
                raise ValueError(f"{k!r}: stage keys always branch; list material or particle "
                                 "keys only")
        return keys

    def with_execution(self, **keys: Any) -> "SweepSpec":
        """A copy with ``execution`` keys replaced (None values are left as they were)."""
        ex = {**self.execution.model_dump(exclude_none=True),
              **{k: v for k, v in keys.items() if v is not None}}
        return self.model_copy(update={"execution": parse_execution(ex)})


_NOT_KEYS = {"self", "args", "kwargs", "job_kwargs", "base_class_kwargs", "job_cls", "loop",
             "asynchronous", "scheduler", "name", "n_workers"}
"""Parameters of the cluster and job classes that lmpflow sets, or that are not options."""


def jobqueue_keys(kind: str) -> set[str]:
    """The keys of ``[execution.jobqueue]`` for ``kind`` (``slurm`` or ``pbs``): lmpflow's
    ``kind`` and ``jobs`` and the keyword parameters of dask-jobqueue's cluster class and of
    its job class (and their bases) in the installed version."""
    import inspect

    try:
        import dask_jobqueue
    except ImportError:
        raise ValueError("dask-jobqueue is not installed here: pip install 'lmpflow[cluster]'"
                         ) from None
    cls = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}[kind]
    keys = {"kind", "jobs"}
    own = next(c for c in cls.__mro__ if "__init__" in c.__dict__)  # JobQueueCluster's
    job_cls = getattr(cls, "job_cls")  # JobQueueCluster passes the rest of its keys to it
    for c in (own, *job_cls.__mro__):
        init = c.__dict__.get("__init__")
        if init is not None and c is not object:
            keys |= {n for n, p in inspect.signature(init).parameters.items()
                     if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    return keys - _NOT_KEYS


def _message(err: ValidationError, prefix: str) -> str:
    lines = []
    for e in err.errors():
        key = ".".join(str(x) for x in e["loc"] if not str(x).startswith("function-"))
        value = e.get("input")
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        ctx = e.get("ctx") or {}
        bound = ", ".join(f"{k} {v}" for k, v in ctx.items()
                          if k in ("gt", "ge", "lt", "le", "expected", "pattern"))
        shown = "" if isinstance(value, dict) else f" = {value!r}"
        lines.append(f"{prefix}{key}{shown}: {msg}" + (f" (allowed: {bound})" if bound else ""))
    return "; ".join(lines)


def parse_execution(raw: Any) -> Execution:
    """``raw`` (a table) as an :class:`Execution`; ConfigError naming the key otherwise."""
    try:
        return Execution.model_validate(raw)
    except ValidationError as err:
        raise ConfigError(_message(err, "execution.")) from None


def parse(raw: Any, folder: str | Path = ".") -> SweepSpec:
    """``raw`` (a sweep TOML's table, or a spec) as a :class:`SweepSpec`; ConfigError naming
    the key, the value and what is allowed otherwise."""
    if isinstance(raw, SweepSpec):
        return raw
    if not isinstance(raw, dict):
        raise ConfigError(f"sweep: a table of keys, not {type(raw).__name__}")
    if "folder" in raw:
        raise ConfigError("sweep key folder: unknown key (the sweep file's own folder)")
    if "_dir" in raw:  # a table from the earlier load_spec, which added its file's folder so
        folder = str(raw["_dir"]) if str(folder) == "." else folder
        raw = {k: v for k, v in raw.items() if k != "_dir"}
    try:
        return SweepSpec.model_validate({"folder": str(folder), **raw})
    except ValidationError as err:
        raise ConfigError(_message(err, "sweep key ")) from None


def load(path: str | Path) -> SweepSpec:
    """Read a sweep TOML (a path, or a shipped name from ``inputs/sweeps``)."""
    path = Path(path)
    if not path.exists():
        from lmpflow.resources import inputs_dir

        shipped = inputs_dir() / "sweeps" / f"{path.name}.toml"
        if not shipped.exists():
            names = sorted(p.stem for p in (inputs_dir() / "sweeps").glob("*.toml"))
            raise ConfigError(f"sweep {str(path)!r}: no such file; shipped sweeps: {names}")
        path = shipped
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from None
    return parse(raw, path.parent)
