"""Every wind type exists three times — schema token, numpy reference, Dr.Jit
kernel — and the three lists must agree (a new type added to one only fails here)."""
from __future__ import annotations

import numpy as np
import pytest

from usdfire import tokens as T
from usdfire.fields import wind
from usdfire.flames import kernels
from usdfire.model import WindBasis


def test_the_three_lists_of_wind_types_agree():
    assert set(wind.FIELD_TYPES) == set(T.WIND_TYPES) == set(kernels._TYPES)


def test_unknown_type_names_the_prim_and_the_type():
    b = WindBasis(path="/World/Fire/Gust", type="tornado", origin=np.zeros(3),
                  direction=np.array([1.0, 0, 0]), speed_times=np.zeros(1), speed_values=np.ones(1),
                  radius=0.0, frequency=1.0)
    with pytest.raises(ValueError, match=r"/World/Fire/Gust: fire:wind:type = 'tornado' is not supported"):
        wind.evaluate_basis(b, np.zeros((1, 3)), 0.0)
    with pytest.raises(ValueError, match=r"/World/Fire/Gust: fire:wind:type = 'tornado'"):
        wind.basis_function(b, kernels._TYPES)
