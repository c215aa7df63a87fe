"""Flame field: closed forms and quadrature (docs/validation.md), falloff, shape
factor, polyline frame, superposition and blending, bake == evaluate."""
import numpy as np
import pytest
from scipy.integrate import quad
from skimage.measure import label

from usdfire.render import field as f
from usdfire.backend import dr

# float32 kernel vs float64 reference: E up to ~10 with asinh of ratios up to
# ~1e3; float32 relative precision 6e-8 times condition numbers ~10-100.
F32_RTOL = 2e-5


@pytest.mark.parametrize("r,z,d,E", [(1, 0.5, 1, 0.9624236501), (0.1, 0, 1, 2.9982229503),
                                     (0.25, 2, 1, 0.6817597335), (0.05, 0.5, 1, 5.9964459006)])
def test_rod_potential_closed_form_values(r, z, d, E):
    # table values are given to 10 digits
    assert f.rod_potential(float(r), float(z), float(d)) == pytest.approx(E, abs=1e-9)
    got = np.array(f.rod_potential(f.Float(r), f.Float(z), f.Float(d)))[0]
    assert got == pytest.approx(E, rel=F32_RTOL)


def test_rod_potential_matches_quadrature_and_limits():
    rng = np.random.default_rng(3)
    for r, z, d in zip(rng.uniform(0.05, 2, 20), rng.uniform(-2, 3, 20), rng.uniform(0.2, 2, 20)):
        q, _ = quad(lambda p: 1.0 / np.sqrt((p - z) ** 2 + r ** 2), 0.0, d, epsabs=1e-13, epsrel=1e-12)
        assert f.rod_potential(r, z, d) == pytest.approx(q, rel=1e-10)
    r, d = 0.3, 1.7
    assert f.rod_potential(r, d / 2, d) == pytest.approx(2 * np.arcsinh(d / (2 * r)), rel=1e-12)
    # far field: E = d/R (1 + O((d/R)^2)); at R = 100 d the relative error is < 1e-4
    R = 100.0
    assert f.rod_potential(R, d / 2, d) == pytest.approx(d / R, rel=1e-4)


@pytest.mark.parametrize("v", [0.5, 1.0, 4.0, 9.0])
def test_falloff_preserves_isovalue(v):
    assert f.falloff(0.0, v) == 0.0
    assert f.falloff(v, v) == pytest.approx(v, rel=1e-12)
    got = np.array(f.falloff(f.Float([0.0, v]), v))
    assert got[0] == 0.0 and got[1] == pytest.approx(v, rel=1e-6)
    assert f.inverse_falloff(f.falloff(0.7, v), v) == pytest.approx(0.7, rel=1e-12)


def test_shape_factor_root_middle_tip():
    d = 2.5
    assert np.allclose(f.shape_factor(np.array([0.0, d / 2, d]), d), [np.e ** -1, 1.0, np.e], rtol=1e-14)
    got = np.array(f.shape_factor(f.Float([0.0, d / 2, d]), d))
    assert np.allclose(got, [np.e ** -1, 1.0, np.e], rtol=1e-6)


def _reference_single(x, root, axis, d, s, v):
    """Independent float64 implementation for a straight skeleton."""
    rel = x - root
    z = rel @ axis
    r = np.linalg.norm(rel - np.outer(z, axis), axis=1)
    zc = np.clip(z, 0, d)
    rp = r * s * (1 + np.exp(2 * zc / d - 1))
    E = np.arcsinh(z / rp) - np.arcsinh((z - d) / rp)
    return f.falloff(E, v)


def test_straight_polyline_field_matches_single_rod_formula():
    rng = np.random.default_rng(0)
    d, w, v = 0.4, 0.12, 4.0
    axis = np.array([0.3, 1.0, 0.2]); axis /= np.linalg.norm(axis)
    root = np.array([0.1, -0.2, 0.3])
    sk = root + np.linspace(0, d, 9)[:, None] * axis         # 8 collinear segments
    fl = f.FlameSkeletons(points=sk, counts=[9], widths=[w])
    prm = f.FieldParams(isovalue=v, cutoff=1e-6, max_reach=50.0)
    x = root + rng.normal(scale=0.15, size=(400, 3)) + 0.5 * d * axis
    got = f.evaluate(fl, x, prm)
    s = d / (2 * w * np.sinh(v / 2))
    ref = _reference_single(x, root, axis, d, s, v)
    keep = ref > prm.cutoff
    assert keep.sum() > 300
    np.testing.assert_allclose(got[keep], ref[keep], rtol=1e-4)  # float32 kernel
    # the width convention: I = v at radius w/2 at mid-height
    mid = root + 0.5 * d * axis
    perp = np.cross(axis, [1.0, 0, 0]); perp /= np.linalg.norm(perp)
    assert f.evaluate(fl, (mid + 0.5 * w * perp)[None], prm)[0] == pytest.approx(v, rel=1e-4)


def _two_flames(gap):
    a = np.array([[0, 0, 0], [0, 0.2, 0], [0, 0.4, 0.0]])
    b = a + [gap, 0, 0]
    return a, b


def test_distant_flames_superpose_and_close_flames_blend():
    prm = f.FieldParams(isovalue=4.0, cutoff=0.12)
    w = 0.1
    xs = np.linspace(-0.2, 1.2, 71)
    ys = np.linspace(-0.1, 0.5, 31)
    zs = np.linspace(-0.15, 0.15, 16)
    G = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), -1).reshape(-1, 3)
    for gap, n_components in [(1.0, 2), (0.13, 1)]:
        a, b = _two_flames(gap)
        both = f.FlameSkeletons(points=np.concatenate([a, b]), counts=[3, 3], widths=[w, w])
        Ia = f.evaluate(f.FlameSkeletons(points=a, counts=[3], widths=[w]), G, prm)
        Ib = f.evaluate(f.FlameSkeletons(points=b, counts=[3], widths=[w]), G, prm)
        Iab = f.evaluate(both, G, prm)
        # superposition holds for any gap (the field is a sum); float32 sums
        np.testing.assert_allclose(Iab, Ia + Ib, rtol=1e-5, atol=1e-6)
        inside = (Iab >= prm.isovalue).reshape(len(xs), len(ys), len(zs))
        assert label(inside, connectivity=1).max() == n_components
        if gap > 0.5:   # distant: each flame's field is exactly 0 at the other
            assert np.all((Ia == 0) | (Ib == 0))
        else:           # close: the midpoint is inside only thanks to the sum
            m = np.array([[gap / 2, 0.2, 0.0]])
            one = f.evaluate(f.FlameSkeletons(points=a, counts=[3], widths=[w]), m, prm)[0]
            assert one < prm.isovalue <= f.evaluate(both, m, prm)[0]


def test_bounding_volume_and_bake_agree_with_direct_evaluation():
    rng = np.random.default_rng(5)
    sks = [np.array([[x, 0, z], [x + 0.02, 0.1, z], [x + 0.05, 0.2, z - 0.01]])
           for x, z in rng.uniform(-0.5, 0.5, (6, 2))]
    fl = f.FlameSkeletons(points=np.concatenate(sks), counts=[3] * 6, widths=rng.uniform(0.03, 0.07, 6))
    prm = f.FieldParams(isovalue=4.0, cutoff=0.12)
    b = f.bake(fl, prm, voxel=0.02)
    nx, ny, nz = b.shape
    idx = np.stack(np.meshgrid(*(np.arange(n) for n in b.shape), indexing="ij"), -1).reshape(-1, 3)
    centres = b.bbox_min + (idx + 0.5) * b.voxel
    I = f.evaluate(fl, centres, prm)
    np.testing.assert_allclose(b.data[..., 0].reshape(-1), I, rtol=1e-5, atol=1e-6)
    # the texture returns the voxel value at a voxel centre
    k = int(np.argmax(I))
    uvw = (centres[k] - b.bbox_min) / (b.bbox_max - b.bbox_min)
    val = b.texture.eval(f.Array3f(*(float(c) for c in uvw)))
    assert np.array(val[0])[0] == pytest.approx(I[k], rel=1e-5)
    # contributions are either 0 (outside E >= E_c) or >= the cutoff
    one = f.evaluate(f.FlameSkeletons(points=sks[0], counts=[3], widths=[0.05]), centres, prm)
    assert np.all((one == 0) | (one >= prm.cutoff * (1 - 1e-5)))


def test_bad_skeleton_input_raises():
    with pytest.raises(ValueError, match="curveVertexCounts"):
        f.FlameSkeletons(points=np.zeros((4, 3)), counts=[3])
    with pytest.raises(ValueError, match="isovalue"):
        f.evaluate(f.FlameSkeletons(points=np.zeros((2, 3)), counts=[2]), np.zeros((1, 3)), f.FieldParams(isovalue=-1))
