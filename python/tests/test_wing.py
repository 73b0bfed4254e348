"""The cantilever (Goland) wing: in-vacuo frequencies against the exact coupled solution,
flutter against an independent frequency-domain solution and the published Goland result,
derivatives against finite differences, and argument checks."""

import re

import lcorom
import numpy as np
import pytest
import wing_reference as ref


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(b))


def structural(p):
    return {k: v for k, v in p.items() if k != "rho"}


def test_natural_frequencies_converge_to_the_exact_coupled_solution():
    # Expected: roots of the exact characteristic determinant of the coupled ODEs
    # (wing_reference.exact_frequencies). Hermite bending converges as h^4 but the linear
    # torsion elements as h^2, and every Goland mode has torsion in it: the observed order
    # is 2. The first frequency lies below the uncoupled first bending frequency
    # 1.8751^2 sqrt(EI/m)/L^2 = 49.49 rad/s, as inertial coupling must make it.
    exact = ref.exact_frequencies(3)
    assert exact[0] < 1.87510407**2 * np.sqrt(9.77e6 / 35.71) / 6.096**2
    errs = np.array([rel(lcorom.Wing(n_elements=n).natural_frequencies(3), exact) for n in (2, 4, 8, 16)])
    assert np.all(errs[1:] < errs[:-1])
    order = np.log2(errs[2] / errs[3])
    assert np.all((order > 1.9) & (order < 2.1)), order
    assert np.all(errs[3] < 3e-3)
    # Both FE frequencies bound the exact ones from above (Rayleigh-Ritz, consistent mass).
    assert np.all(np.array(lcorom.Wing(n_elements=16).natural_frequencies(3)) > exact)


def test_uncoupled_bending_converges_as_h4_and_torsion_as_h2():
    # Expected: with the c.g. on the elastic axis the exact solution decouples (same exact
    # determinant); modes 1 and 4 are bending (Hermite: error O(h^4)), 2 and 3 torsion and
    # second bending... identified by the exact values 49.49 (1st bending, 1.8751^2
    # sqrt(EI/m)/L^2), 87.09 (1st torsion, pi/(2L) sqrt(GJ/I)).
    p = dict(ref.GOLAND, centre_of_gravity=ref.GOLAND["elastic_axis"])
    exact = ref.exact_frequencies(4, p)
    assert abs(exact[0] - 1.87510407**2 * np.sqrt(9.77e6 / 35.71) / 6.096**2) < 1e-8 * exact[0]
    assert abs(exact[1] - np.pi / (2 * 6.096) * np.sqrt(0.987e6 / 8.64)) < 1e-8 * exact[1]
    e8, e16 = (rel(lcorom.Wing(n_elements=n, **structural(p)).natural_frequencies(4), exact) for n in (8, 16))
    order = np.log2(e8 / e16)
    assert 3.8 < order[0] < 4.2 and 3.8 < order[3] < 4.2, order
    assert 1.9 < order[1] < 2.1, order


def test_root_spring_frequencies_converge_to_the_exact_solution():
    # Expected: exact determinant with the root condition GJ theta'(0) = k theta(0).
    k = 2.0e6
    exact = ref.exact_frequencies(3, root_stiffness=k)
    e8, e16 = (rel(lcorom.Wing(n_elements=n, root_stiffness=k).natural_frequencies(3), exact) for n in (8, 16))
    order = np.log2(e8 / e16)
    assert np.all((order > 1.9) & (order < 2.1)), order
    assert np.all(e16 < 3e-3)


def test_flutter_matches_the_frequency_domain_solution_with_jones_function():
    # Expected: the p-k solution (wing_reference.flutter) built independently from
    # Theodorsen's loads with Jones's rational C(k), on the same structural matrices. At the
    # flutter point (a purely imaginary eigenvalue) eliminating the lag states gives exactly
    # that C(k), so the two agree to solver precision.
    for n in (4, 8):
        w = lcorom.Wing(n_elements=n)
        f = w.flutter(125.0, 155.0)
        uj, oj = ref.flutter(w, ref.jones, 120.0, 160.0)
        assert rel(f.u, uj) < 1e-6 and rel(f.frequency, oj) < 1e-6, (f, uj, oj)
        assert abs(f.eigenvalue.real) < 1e-8 * f.frequency


def test_flutter_converges_toward_the_published_goland_result():
    # Expected: Goland (1945) and later strip-theory analyses, 137.2 m/s and 70.7 rad/s at sea
    # level. Measured (benches/wing_convergence.py): the speed converges as h^2 to about
    # 137.33 m/s with Jones's C(k) and 137.0 m/s with Theodorsen's; the frequency to 69.35
    # and 70.0 rad/s. Jones's approximation moves the speed by +0.27 % and the frequency by
    # -0.96 % relative to Theodorsen's exact C(k) (p-k on the same discretisation).
    us, omegas = [], []
    for n in (4, 8, 16):
        f = lcorom.Wing(n_elements=n).flutter(125.0, 155.0)
        us.append(f.u)
        omegas.append(f.frequency)
    d = np.abs(np.diff(us))
    assert d[1] < 0.3 * d[0]  # h^2: the change shrinks by about 4 per halving
    assert rel(us[-1], 137.2) < 3e-3
    assert rel(omegas[-1], 70.7) < 2.5e-2
    w = lcorom.Wing(n_elements=8)
    ut, ot = ref.flutter(w, ref.theodorsen, 120.0, 160.0)
    uj, oj = ref.flutter(w, ref.jones, 120.0, 160.0)
    assert rel(ut, 137.2) < 2e-3 and rel(ot, 70.7) < 1.5e-2
    assert 1e-3 < (uj - ut) / ut < 5e-3
    assert -1.5e-2 < (oj - ot) / ot < -5e-3


def test_residual_and_jacobian_against_central_differences():
    # Expected: R(0) = 0 (equilibrium) and central differences of R (exact for the linear
    # part up to rounding).
    w = lcorom.Wing(n_elements=2, root_stiffness=3e5, beta3=20.0, beta5=100.0, damping_mass=0.2)
    n = w.n
    u = 100.0
    assert np.all(w.residual(np.zeros(n), u) == 0.0)
    a = w.jacobian(u)
    h = 1e-6
    fd = np.column_stack(
        [(w.residual(h * e, u) - w.residual(-h * e, u)) / (2 * h) for e in np.eye(n)]
    )
    assert np.max(np.abs(fd - a)) < 1e-7 * np.max(np.abs(a))


def test_state_layout_params_and_simulation():
    w = lcorom.Wing(n_elements=3, root_stiffness=1e6)
    assert w.dof_names == ["theta0"] + [f"{k}{i}" for i in (1, 2, 3) for k in ("w", "slope", "theta")]
    assert w.n == 4 * 10 + 2 and len(w.state_names) == w.n
    assert w.strain_names == ["theta0"] + [
        f"{k}{i}{e}" for i in (1, 2, 3) for k, e in (("kappa", "_in"), ("kappa", "_out"), ("theta", ""))
    ]
    assert w.state_names[: len(w.dof_names)] == w.strain_names
    assert w.state_names[len(w.dof_names)] == "theta0_dot"
    assert w.params["root_stiffness"] == 1e6 and w.params["n_elements"] == 3
    assert lcorom.Wing().params["root_stiffness"] is None
    # Below the flutter speed a tip disturbance decays; the state is SI (m, rad).
    w = lcorom.Wing(n_elements=2)
    w0 = np.zeros(w.n)
    w0[w.state_names.index("theta2")] = 0.01
    sol = w.simulate(100.0, 2.0, w0=w0, t_eval=np.linspace(0.0, 2.0, 201))
    tip = sol.y[w.state_names.index("theta2")]
    assert np.max(np.abs(tip[-50:])) < 0.5 * np.max(np.abs(tip[:50]))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(n_elements=0), "n_elements"),
        (dict(n_elements=-3), "n_elements"),
        (dict(rho=-1.0), "rho"),
        (dict(root_stiffness=-5.0), "root_stiffness"),
        (dict(beta3=2.0), "beta3"),
        (dict(root_stiffness=1e5, beta5=float("nan")), "beta5"),
        (dict(chord=0.0), "chord"),
        (dict(elastic_axis=1.5), "elastic_axis"),
        (dict(inertia=0.5), "inertia"),
        (dict(ei=-1.0), "ei"),
        (dict(gj=float("inf")), "gj"),
        (dict(damping_stiffness=-1e-3), "damping_stiffness"),
    ],
)
def test_invalid_parameters_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        lcorom.Wing(**kwargs)


def test_natural_frequencies_argument():
    w = lcorom.Wing(n_elements=2)
    with pytest.raises(ValueError, match="k"):
        w.natural_frequencies(0)
    with pytest.raises(ValueError, match="k"):
        w.natural_frequencies(7)


def test_default_flutter_matches_the_frequency_domain_solution_on_both_paths():
    # Expected: the independent p-k solution with Jones's C(k) (wing_reference.flutter), as
    # in the test above. Without a range the search covers the wing's default (10, 400) m/s;
    # N = 4 (n = 50) takes the dense scan, N = 8 (n = 98) the shift-invert path (the two
    # agree to 1e-8 with each other: tests/shift_invert.rs).
    for n in (4, 8):
        w = lcorom.Wing(n_elements=n)
        f = w.flutter()
        uj, oj = ref.flutter(w, ref.jones, 120.0, 160.0)
        assert rel(f.u, uj) < 1e-6 and rel(f.frequency, oj) < 1e-6, (n, f, uj, oj)
        assert abs(f.eigenvalue.real) < 1e-8 * f.frequency
        assert w.flutter_speed() == f.u


def test_eigen_without_shift_gives_the_rightmost_low_modes():
    # Expected: the dense decomposition of the same Jacobian. At N = 2 (n = 26, dense path)
    # the k eigenvalues with Im >= 0 of largest real part exactly; at N = 8 (sparse path)
    # the dense complex eigenvalues nearest i*omega_j for the k + 2 lowest in-vacuo
    # frequencies omega_j (distinct ones), the k of largest real part.
    w = lcorom.Wing(n_elements=2)
    dv = w.eigen(100.0).values
    e = w.eigen(100.0, k=4)
    top = dv[dv.imag >= 0][:4]
    np.testing.assert_allclose(e.values, top, rtol=1e-10)
    w = lcorom.Wing(n_elements=8)
    dv = w.eigen(100.0).values
    cx = dv[dv.imag > 0]
    near = {complex(cx[np.argmin(np.abs(cx - 1j * f))]) for f in w.natural_frequencies(5)}
    near = sorted(near, key=lambda l: -l.real)[:3]
    e = w.eigen(100.0, k=3)
    np.testing.assert_allclose(e.values, near, rtol=1e-9)
    a = w.jacobian(100.0)
    np.testing.assert_allclose(a @ e.right, e.right * e.values, rtol=0, atol=1e-6 * np.abs(a).max() ** 0.5)


def test_wing_pickles_to_an_equal_model():
    # Expected: the original wing itself. Equal parameters give the same matrices, so the
    # residual of the copy is bit-identical at any state.
    import pickle

    w = lcorom.Wing(n_elements=3, root_stiffness=2.0e6, beta3=3.0, beta5=-1.0, rho=1.0, damping_mass=0.2)
    c = pickle.loads(pickle.dumps(w))
    assert type(c) is lcorom.Wing and c.params == w.params and repr(c) == repr(w)
    x = np.sin(np.arange(w.n) * 0.7) * 1e-2
    for u, wg in ((50.0, 0.0), (137.0, 0.3)):
        assert np.array_equal(c.residual(x, u, wg), w.residual(x, u, wg))


def test_wing_reduced_model_builds_identically_in_a_process_pool():
    # Expected: the serial finite-difference build; each worker process receives the pickled
    # wing, and every evaluation is assembled in plan order, so the ROM is bit-identical.
    import concurrent.futures as cf
    import multiprocessing

    w = lcorom.Wing(n_elements=2, root_stiffness=2.0e6, beta3=3.0)
    u0 = 120.0
    e = w.eigen(u0, k=2, sigma=60j)
    opts = dict(order=3, param_order=1, method="fd", batch_size=16)
    serial = lcorom.Rom.from_modes(w, u0, e.values, e.right, e.left, **opts)
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        pooled = lcorom.Rom.from_modes(w, u0, e.values, e.right, e.left, executor=ex, **opts)
    assert np.array_equal(pooled.eigenvalues, serial.eigenvalues)
    ts, tp = serial.terms, pooled.terms
    assert len(ts) == len(tp) and len(ts) > 0
    assert all(np.array_equal(a, b) and np.array_equal(c, d) for (a, c), (b, d) in zip(ts, tp))


def test_strains_and_displacements_are_inverse_and_give_the_tip_deflection():
    # Expected: w(y) = y^2 (3L - y) / 6, the cantilever's shape under a tip load, is cubic and
    # so exact in the Hermite elements; its curvature is L - y and w(L) = L^3 / 3.
    w = lcorom.Wing(n_elements=7)
    L = w.params["semi_span"]
    node = lambda name: float(re.sub(r"\D", "", name)) * L / 7
    d = np.array(
        [
            node(n) ** 2 * (3 * L - node(n)) / 6 if n.startswith("w")
            else node(n) * (2 * L - node(n)) / 2 if n.startswith("slope")
            else 0.01 * node(n)
            for n in w.dof_names
        ]
    )
    q = w.strains(d)
    kin = [i for i, n in enumerate(w.strain_names) if n.endswith("_in")]
    y_in = np.array([(float(re.sub(r"\D", "", w.strain_names[i])) - 1) * L / 7 for i in kin])
    assert np.max(np.abs(q[kin] - (L - y_in))) < 1e-12 * L
    assert np.max(np.abs(w.displacements(q) - d)) < 1e-12 * L**3
    state = np.zeros(w.n)
    state[: len(q)] = q
    sol = w.simulate(50.0, 1e-9, w0=1e-3 * state, t_eval=[0.0], outputs=["tip_bending"])
    assert abs(sol.y[0, 0] - 1e-3 * L**3 / 3) < 1e-12 * L**3
    with pytest.raises(ValueError, match="dofs"):
        w.strains(np.zeros(3))
    with pytest.raises(ValueError, match="q"):
        w.displacements([np.nan] * len(q))


def test_large_wing_keeps_the_bending_frequency_to_rounding():
    # Expected: with the c.g. on the elastic axis the first mode is pure bending,
    # 1.8751^2 sqrt(EI/m) / L^2 = 49.4895 rad/s, and the Hermite elements' O(h^4) error is
    # below 1e-13 at N = 3000. Nodal deflections would leave it to rounding of order
    # eps (omega_max / omega_1)^2, about 1e-3 here; the strain states keep it to ~1e-9.
    w = lcorom.Wing(n_elements=3000, rho=0.0, centre_of_gravity=0.33)
    exact = 1.8751040687119611**2 * np.sqrt(9.77e6 / 35.71) / 6.096**2
    e = w.eigen(50.0, k=1, sigma=49.5j)
    assert abs(e.values[0].imag - exact) < 1e-8 * exact, e.values[0]
    assert abs(e.values[0].real) < 1e-8 * exact
