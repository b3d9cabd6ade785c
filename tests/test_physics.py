"""Derived numbers against the worked values of the physics notes."""

import pytest

from lmpflow.model import config, physics


def test_collision_numbers_of_table_12_1():
    d = config.load("chapter").derived()
    assert d.smallest_pair.m_r == pytest.approx(523.6, rel=1e-4)
    assert d.smallest_pair.t_c == pytest.approx(0.2279, rel=1e-3)
    assert d.smallest_pair.e_n == pytest.approx(0.804, rel=1e-3)
    assert d.smallest_pair.t_c_over_dt == pytest.approx(61.6, rel=1e-3)
    assert d.mean_pair.t_c == pytest.approx(0.6432, rel=1e-3)
    assert d.mean_pair.e_n == pytest.approx(0.926, rel=1e-3)


@pytest.mark.parametrize("ratio,expected", [(0.001, 0.059), (0.2, 0.837), (2 / 7, 1.0),
                                            (0.8, 1.673)])
def test_tangential_mode_ratio(ratio, expected):
    assert physics.tangential_frequency_ratio(ratio) == pytest.approx(expected, abs=1e-3)


def test_overdamped_contact_has_no_collision_time():
    with pytest.raises(ValueError, match="overdamped"):
        physics.collision_time(1.0, 100.0, 1.0)


# -- the stability checker follows the measured map (BENCHMARKS.md, lmpflow bench stability) --
def _dt_for(eff: float, kt_over_kn: float = 0.2) -> float:
    d = config.load("default", [f"material.kt_over_kn={kt_over_kn}"]).derived()
    return eff * d.dt / d.dt_over_tc


def _problems(overrides):
    try:
        scene = config.load("default", overrides)
    except config.ConfigError as err:
        return "refused", str(err)
    return ("warned" if scene.warnings() else "ok"), " ".join(scene.warnings())


@pytest.mark.parametrize("eff, expected", [(0.05, "ok"), (0.12, "warned"), (0.48, "warned"),
                                           (0.52, "refused")])
def test_time_step_bound_on_both_sides(eff, expected):
    verdict, text = _problems([f"integration.dt={_dt_for(eff)!r}"])
    assert verdict == expected, text
    if expected == "refused":
        assert "integration.dt" in text and "dt/t_c < 0.5" in text


def test_the_tangential_mode_moves_the_time_step_bound():
    dt = _dt_for(0.45, kt_over_kn=0.2)  # fine with k_t/k_n = 0.2 ...
    assert _problems([f"integration.dt={dt!r}"])[0] == "warned"
    verdict, text = _problems([f"integration.dt={dt!r}", "material.kt_over_kn=0.8"])
    assert verdict == "refused" and "tangential/normal frequency 1.67" in text  # ... not 0.8


@pytest.mark.parametrize("x, expected", [(0.05, "ok"), (1.4, "warned"), (1.6, "refused")])
def test_damping_bound_on_both_sides(x, expected):
    d = config.load("default").derived()
    gamma_b = x * d.m_min / d.dt  # background damping of the smallest sphere dominates
    verdict, text = _problems([f"material.gammab_over_gamman={gamma_b / 1000.0!r}"])
    assert verdict == expected, text


def test_a_compression_that_ends_above_the_quasi_static_inertial_number_warns():
    assert _problems(["stages.load.strain_rate=1e-4"])[0] == "ok"
    verdict, text = _problems(["stages.load.strain_rate=1e-2"])
    assert verdict == "warned" and "stages.load.strain_rate" in text and "inertial" in text
    assert physics.inertial_number(1e-2, 2.0, 2000.0, 0.022, 1e5) == pytest.approx(
        1e-2 * 2 * (2000 * 2 / (0.022 * 1e5)) ** 0.5)
