"""The vegetation force law and its inverse in speed."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.terrain.vegetation import VegetationDrag


@settings(max_examples=60, deadline=None)
@given(
    st.floats(1.0, 3000.0),
    st.floats(0.0, 3.0),
    # pure Coulomb, or a speed-dependent share large enough for the inverse to be well posed
    # (at a -> 0 the fast branch divides a cancellation by a)
    st.one_of(st.just(0.0), st.floats(1e-3, 1.0)),
    st.floats(0.02, 0.5),
    st.floats(0.2, 2.0),
)
def test_speed_at_inverts_the_force_law(resistance, speed, viscous, scale, reference):
    drag = VegetationDrag(viscous_fraction=viscous, speed_scale=scale, reference_speed=reference)
    push = drag.force(resistance, speed)
    got = float(drag.speed_at(np.array(resistance), np.array(push)))
    if viscous == 0.0 and speed >= scale:
        assert got == np.inf  # pure Coulomb past the knee: any speed meets the push
    else:
        assert got == pytest.approx(speed, rel=1e-9, abs=1e-12)


def test_speed_at_is_monotone_in_the_push_and_falls_as_one_over_r_when_crawling():
    drag = VegetationDrag()
    pushes = np.linspace(0.0, 600.0, 61)
    v = drag.speed_at(np.full(61, 800.0), pushes)
    assert np.all(np.diff(v) > 0) and v[0] == 0.0
    # below speed_scale the law is linear in v: v = P / (R ((1 - a) / s + a / v_ref))
    slow = drag.speed_at(np.array([1000.0, 2000.0]), np.array([300.0, 300.0]))
    np.testing.assert_allclose(slow, 300.0 / (np.array([1000.0, 2000.0]) * 5.5), rtol=1e-12)
