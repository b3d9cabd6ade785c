"""Numbers and run names as a figure or a table shows them.

* :func:`value_error`: a value to its uncertainty's precision (``0.6602 ± 0.0004``,
  ``5.55 ± 0.21``, ``(1.20 ± 0.03)e-13``), as plain text or as TeX for a figure. Between
  1e-3 and 1e5 it is :func:`lmpflow.io.tables.plus_minus` (Table 12.2's cells, one rule for
  both); outside, the value and its error share one power of ten instead of printing
  "0.0000000 ± <1e-07".
* :func:`tex_number`: a parameter value for a legend, ``10^{-3}`` rather than ``1e-03``.
* :func:`run_name` / :func:`run_names`: a run named by its parameters ("μ = 0.1, ε̇ = 10⁻⁶"),
  not by its folder's hash; the names of a set of runs show the parameters that differ.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from lmpflow.io.tables import plus_minus
from lmpflow.post.params import differing, disambiguate

FIXED_RANGE = (1e-3, 1e5)
"""Magnitudes shown in fixed notation; smaller and larger ones share a power of ten."""

PARAMETER_SYMBOLS: dict[str, tuple[str, str]] = {
    "mu": ("μ", r"\mu"),
    "strain_rate": ("ε̇", r"\dot\varepsilon_v"),
    "kt_over_kn": ("k_t/k_n", r"k_t/k_n"),
    "gamma_n": ("γ_n", r"\gamma_n"),
    "gammat_over_gamman": ("γ_t/γ_n", r"\gamma_t/\gamma_n"),
    "n": ("N", "N"),
    "seed": ("seed", r"\mathrm{seed}"),
}
"""Run parameter -> (plain-text symbol, TeX symbol), in the order a run's name lists them."""

POWER_KEYS = frozenset({"strain_rate"})
"""Parameters always written as a power of ten (the chapter's rates: 10^-6 ... 10^-9)."""

_SUPERSCRIPT = str.maketrans("0123456789-+", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁺")


def _digits_of(err: float) -> int:
    """Decimals that show ``err`` to its first significant digit, two where that digit is 1
    or 2 (as :func:`lmpflow.io.tables.plus_minus`): 0.0004 -> 4, 0.21 -> 2, 3 -> 0."""
    first = float(f"{err:.1e}")
    return -math.floor(math.log10(first)) + (1 if f"{first:.1e}"[0] in "12" else 0)


def value_error(value: float | None, err: float | None, digits: int = 4,
                flag: str | None = None, tex: bool = False) -> str:
    """``value ± err`` with the value rounded to the error's precision.

    Parameters
    ----------
    value, err
        The number and its uncertainty (one standard error, or whatever the caller states);
        ``err`` None, 0 or not finite: unknown.
    digits
        Decimals where the error is unknown, in fixed notation (significant digits, less
        one, in powers-of-ten notation).
    flag
        Why a value failed: a failed or flagged value without an error is "– (flag)", never
        "0.00 ± 0.00".
    tex
        TeX for a matplotlib label (``$(1.20 \\pm 0.03)\\times10^{-13}$``) instead of text.

    Returns
    -------
    str
        ``0.6602 ± 0.0004``, ``5.55 ± 0.21``, ``(1.20 ± 0.03)e-13``, ``1230 ± 250``, "–".
    """
    if value is None or not math.isfinite(value):
        return f"– ({flag})" if flag else "–"
    known = err is not None and math.isfinite(err) and err > 0
    lo, hi = FIXED_RANGE
    if value == 0 or lo <= abs(value) < hi:
        text = plus_minus(value, err, digits, flag)
        return _tex(text) if tex and not text.startswith("–") else text
    if not known and flag:
        return f"– ({flag})"
    if not known:
        mant, _, exp = f"{value:.{max(digits - 1, 0)}e}".partition("e")
        return _sci(mant, None, int(exp), tex)
    assert err is not None
    decimals = _digits_of(err)  # of the value, in absolute terms
    rounded = round(value, decimals)
    power = math.floor(math.log10(abs(rounded) if rounded else err))
    d = max(decimals + power, 0)
    return _sci(f"{rounded / 10.0 ** power:.{d}f}", f"{err / 10.0 ** power:.{d}f}", power, tex)


def _sci(mant: str, err: str | None, power: int, tex: bool) -> str:
    if not tex:
        return f"{mant}e{power}" if err is None else f"({mant} ± {err})e{power}"
    body = mant if err is None else rf"({mant} \pm {err})"
    return rf"${body}\times10^{{{power}}}$"


def _tex(text: str) -> str:
    return "$" + text.replace("±", r"\pm") + "$"


def tex_number(x: float, power: bool = False) -> str:
    """``x`` for a TeX label: ``0.1``, ``1000``, ``10^{-3}``, ``2\\times10^{-4}`` (no ``$``).

    A power of ten where ``%g`` would write an exponent, or always with ``power``."""
    if not math.isfinite(x):
        return r"\mathrm{nan}" if math.isnan(x) else (r"\infty" if x > 0 else r"-\infty")
    g = f"{x:g}"
    if x == 0 or (not power and "e" not in g):
        return g
    m, _, e = f"{x:.2e}".partition("e")
    mant = f"{float(m):g}"
    if mant in ("1", "-1"):
        return mant[:-1] + f"10^{{{int(e)}}}"
    return rf"{mant}\times10^{{{int(e)}}}"


def plain_number(x: float, power: bool = False) -> str:
    """``x`` as text: ``0.1``, ``10⁻³``, ``2×10⁻⁴`` (the plain twin of :func:`tex_number`)."""
    t = tex_number(x, power)
    if "10^{" not in t:
        return t.replace(r"\mathrm{nan}", "nan").replace(r"\infty", "∞")
    mant, _, exp = t.partition("10^{")
    return mant.replace(r"\times", "×") + "10" + exp.rstrip("}").translate(_SUPERSCRIPT)


def run_name(params: Mapping[str, float], keys: Sequence[str] = ("mu", "strain_rate"),
             tex: bool = False) -> str:
    """A run named by its parameters ``keys`` (of :data:`PARAMETER_SYMBOLS`): "μ = 0.1,
    ε̇ = 10⁻⁶", or in TeX ``$\\mu = 0.1$, $\\dot\\varepsilon_v = 10^{-6}$``.

    Raises
    ------
    KeyError
        A key the run does not have, or one with no symbol (named, with the allowed ones).
    """
    parts = []
    for k in keys:
        if k not in PARAMETER_SYMBOLS or k not in params:
            raise KeyError(f"run parameter {k!r}: unknown; allowed: "
                           f"{sorted(set(PARAMETER_SYMBOLS) & set(params))}")
        plain, sym = PARAMETER_SYMBOLS[k]
        v = float(params[k])
        parts.append(rf"${sym} = {tex_number(v, k in POWER_KEYS)}$" if tex else
                     f"{plain} = {plain_number(v, k in POWER_KEYS)}")
    return ", ".join(parts)


def varying_keys(params: Sequence[Mapping[str, float]]) -> list[str]:
    """The parameters (of :data:`PARAMETER_SYMBOLS`, in its order) whose values differ
    between these runs; ``mu`` when none does."""
    return differing(params, list(PARAMETER_SYMBOLS))


def run_names(params: Sequence[Mapping[str, float]], labels: Sequence[str] | None = None,
              tex: bool = False) -> list[str]:
    """One name per run, by the parameters that differ between them (:func:`varying_keys`);
    runs that still share a name get their ``labels`` (folder names) appended."""
    keys = varying_keys(params)
    names = [run_name(p, keys, tex) for p in params]
    return names if labels is None else disambiguate(names, labels)
