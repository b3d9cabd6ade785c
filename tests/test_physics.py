"""Derived numbers against the worked values of the physics notes."""

import pytest

from lmpflow import config, physics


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
