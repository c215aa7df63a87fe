"""Smoke and hot gas from the fluid solver → :class:`usdfire.render.volumes.EmissiveVolume`.

The fluid writes cell-centred ``density`` (smoke) and ``temperature`` (K) grids
(:class:`usdfire.model.Grid`). Here they become a participating medium:

* extinction ``σ_t = extinction · density`` (1 / stage unit; ``extinction`` is
  per unit smoke density), single-scattering ``albedo`` (grey, in [0, 1]);
* emission by Kirchhoff's law: the absorbing part ``σ_a = σ_t (1 − albedo)``
  (plus an optional clear-gas emissivity) radiates blackbody radiance
  ``L(T)``: ``emission = (σ_a + gas_emissivity) · L_rgb(T) · 2^exposure / Y(T_ref)``.

``L_rgb(T)`` (:func:`blackbody_rgb`) is Planck's spectral radiance integrated
against the CIE 1931 2° colour-matching functions (the official 1 nm table as
shipped by Mitsuba 3, ``mi.cie1931_xyz``; :func:`cie_xyz_fit` is the
multi-lobe Gaussian fit of Wyman, Sloan & Shirley 2013, kept for machines
without Mitsuba and as a cross-check) over 360–830 nm, giving XYZ in
W·sr⁻¹·m⁻² (×683 lm/W is luminance), then the linear-sRGB (D65) matrix;
negative (out-of-gamut) components are clipped to 0.

**Exposure**: ``exposure`` is in stops. With exposure 0 an optically thick
cloud at ``t_ref`` (default 1500 K, a sooty flame) has luminance Y = 1 in
render units; +1 doubles all emission. The ratio between temperatures is the
physical one (a 3000 K region is ~200× brighter in Y than 1500 K).

Numpy throughout; Mitsuba is used once, lazily, to read its CIE table (its
variant is left as the caller set it, else ``usdfire.backend.MITSUBA_VARIANT``).
"""
from __future__ import annotations

import numpy as np

from usdfire.render.volumes import EmissiveVolume
from usdfire.model import Grid

H_PLANCK = 6.62607015e-34    #: J s
C_LIGHT = 2.99792458e8       #: m / s
K_BOLTZMANN = 1.380649e-23   #: J / K
SIGMA_SB = 5.670374419e-8    #: W m⁻² K⁻⁴

#: XYZ → linear sRGB (IEC 61966-2-1, D65 white)
XYZ_TO_SRGB = np.array([[3.2406, -1.5372, -0.4986],
                        [-0.9689, 1.8758, 0.0415],
                        [0.0557, -0.2040, 1.0570]])

_LAMBDA_NM = np.arange(360.0, 831.0, 1.0)


def planck(lambda_m: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Spectral radiance B_λ(T), W·sr⁻¹·m⁻²·m⁻¹ (λ in metres, T in K > 0; broadcasts)."""
    lam = np.asarray(lambda_m, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    x = H_PLANCK * C_LIGHT / (lam * K_BOLTZMANN * np.maximum(T, 1e-30))
    with np.errstate(over="ignore"):
        return 2.0 * H_PLANCK * C_LIGHT ** 2 / lam ** 5 / np.expm1(np.minimum(x, 700.0))


def blackbody_radiance(T) -> np.ndarray:
    """Total radiance ∫ B_λ dλ, W·sr⁻¹·m⁻², by quadrature over 10 nm–1 cm (≈ σT⁴/π)."""
    T = np.atleast_1d(np.asarray(T, dtype=np.float64))
    lam = np.geomspace(1e-8, 1e-2, 4000)
    B = planck(lam[None, :], T[:, None])
    return np.trapz(B, lam, axis=1)


def cie_xyz_fit(lambda_nm: np.ndarray) -> np.ndarray:
    """CIE 1931 2° colour-matching functions, Wyman et al. 2013 multi-lobe fit, (…, 3).

    Good to ~1e-3 in chromaticity above 2000 K; ~1e-2 at 1000 K (its red tail is off).
    """
    lam = np.asarray(lambda_nm, dtype=np.float64)

    def g(mu, s1, s2):
        s = np.where(lam < mu, s1, s2)
        return np.exp(-0.5 * ((lam - mu) / s) ** 2)

    x = 1.056 * g(599.8, 37.9, 31.0) + 0.362 * g(442.0, 16.0, 26.7) - 0.065 * g(501.1, 20.4, 26.2)
    y = 0.821 * g(568.8, 46.9, 40.5) + 0.286 * g(530.9, 16.3, 31.1)
    z = 1.217 * g(437.0, 11.8, 36.0) + 0.681 * g(459.0, 26.0, 13.8)
    return np.stack([x, y, z], axis=-1)


_CMF_CACHE: list[np.ndarray] = []


def cie_table() -> np.ndarray:
    """(471, 3) CIE 1931 x̄ȳz̄ at 360..830 nm (1 nm) from Mitsuba, else the fit."""
    if not _CMF_CACHE:
        try:
            from usdfire.backend import MITSUBA_VARIANT, from_numpy
            import mitsuba as mi
            if mi.variant() is None:
                mi.set_variant(MITSUBA_VARIANT)
            if mi.variant().startswith("scalar"):
                tab = np.array([np.array(mi.cie1931_xyz(float(l))) for l in _LAMBDA_NM])
            else:
                tab = np.array(mi.cie1931_xyz(from_numpy(mi.Float, _LAMBDA_NM))).T
            if tab.shape != (_LAMBDA_NM.size, 3):
                raise ValueError(tab.shape)
        except Exception:  # pragma: no cover - a farm node without mitsuba
            tab = cie_xyz_fit(_LAMBDA_NM)
        _CMF_CACHE.append(np.asarray(tab, dtype=np.float64))
    return _CMF_CACHE[0]


def blackbody_xyz(T) -> np.ndarray:
    """CIE XYZ of a blackbody, W·sr⁻¹·m⁻² (Y × 683 = luminance in cd/m²); shape (…, 3)."""
    T = np.asarray(T, dtype=np.float64)
    B = planck(_LAMBDA_NM * 1e-9, T[..., None])          # (…, L) per metre of wavelength
    return np.einsum("...l,lc->...c", B, cie_table()) * 1e-9     # 1 nm steps


def blackbody_rgb(T_kelvin) -> np.ndarray:
    """Linear-sRGB radiance of a blackbody at T (K), W·sr⁻¹·m⁻² scale, clipped >= 0; (…, 3)."""
    xyz = blackbody_xyz(T_kelvin)
    return np.maximum(xyz @ XYZ_TO_SRGB.T, 0.0)


def _rgb_table(t_max: float, n: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    ts = np.linspace(0.0, max(t_max, 1.0), n)
    rgb = np.zeros((n, 3))
    rgb[1:] = blackbody_rgb(ts[1:])
    return ts, rgb


def blackbody_rgb_grid(T: np.ndarray) -> np.ndarray:
    """:func:`blackbody_rgb` for a large array, via a 2048-entry table (linear in T; < 0.1% error)."""
    T = np.asarray(T, dtype=np.float64)
    ts, tab = _rgb_table(float(np.max(T)) if T.size else 1.0)
    flat = T.ravel()
    out = np.stack([np.interp(flat, ts, tab[:, c]) for c in range(3)], axis=-1)
    return out.reshape(T.shape + (3,))


def smoke_volume(density: Grid, temperature: Grid, exposure: float = 0.0, *,
                 extinction: float = 10.0, albedo: float = 0.5, t_ref: float = 1500.0,
                 gas_emissivity: float = 0.0, name: str = "Smoke") -> EmissiveVolume:
    """An :class:`EmissiveVolume` from one frame of the fluid's density and temperature grids.

    ``extinction`` (1 / stage unit per unit density, >= 0), ``albedo`` in [0, 1],
    ``exposure`` in stops, ``t_ref`` in K (> 0), ``gas_emissivity`` (1 / stage
    unit, >= 0) lets clear hot gas glow too.
    """
    if density.data.shape != temperature.data.shape or density.data.ndim != 3:
        raise ValueError(f"{name}: density {density.data.shape} and temperature {temperature.data.shape} "
                         f"must be matching (nx, ny, nz) grids")
    if not (np.isclose(density.voxel_size, temperature.voxel_size)
            and np.allclose(density.origin, temperature.origin)):
        raise ValueError(f"{name}: density and temperature grids must share voxel size and origin")
    for label, v, ok in (("extinction", extinction, extinction >= 0), ("albedo", albedo, 0 <= albedo <= 1),
                         ("t_ref", t_ref, t_ref > 0), ("gas_emissivity", gas_emissivity, gas_emissivity >= 0),
                         ("exposure", exposure, np.isfinite(exposure))):
        if not (np.isfinite(v) and ok):
            raise ValueError(f"{name}: {label} = {v!r} is out of range")
    h = float(density.voxel_size)
    sigma_t = (extinction * np.maximum(density.data, 0.0)).astype(np.float32)
    sigma_a = sigma_t * (1.0 - albedo) + gas_emissivity
    scale = 2.0 ** exposure / float(blackbody_xyz(t_ref)[1])
    L = blackbody_rgb_grid(np.maximum(temperature.data, 0.0))
    emission = (sigma_a[..., None] * L * scale).astype(np.float32)
    lo = np.asarray(density.origin, dtype=np.float64) - 0.5 * h
    hi = lo + np.asarray(density.data.shape) * h
    return EmissiveVolume(name=name, bbox_min=lo, bbox_max=hi, sigma_t=sigma_t,
                          albedo=np.full(3, albedo, dtype=np.float32), emission=emission)
