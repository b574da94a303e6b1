"""Periodic H-infinity dynamic output feedback by cyclic LMIs (lmi.design.hinf_output_feedback).

Independent references:

* state feedback: the optimum of :func:`lmi.design.hinf.hinf_state_feedback` (another LMI,
  in (Q, Y = KQ)) and the gamma-bisection on the cyclic state-feedback game Riccati
  equation of ``tests/test_lmi_hinf.py`` (SciPy DARE, no LMI);
* output feedback: a gamma-bisection on the discrete two-Riccati conditions, written here
  (slycot, hence python-control's ``hinfsyn``, is not installed).  gamma is achievable by a
  (proper, D_c allowed) dynamic output feedback iff (i) the game Riccati equation of the
  plant has its stabilizing solution X >= 0 with the *full-information* inertia condition
  (M = D'D - diag(gamma^2 I, 0) + B'XB, B = [B1 B2], D = [D11 D12]: M_uu > 0 and
  M_ww - M_wu M_uu^{-1} M_uw < 0 -- in discrete time u_k may see w_k through D_c D21, so
  the state-feedback condition M_ww < 0 is too strong), (ii) the same holds for the dual
  plant (A', C1', C2', B1', D11', D21') with solution Y, and (iii) rho(X Y) < gamma^2
  (Stoorvogel 1992; Gahinet & Apkarian 1994: the three conditions of the elimination lemma,
  the first two being the full-information and full-control problems, each LMI's solution
  set closing on the stabilizing Riccati solution).  A periodic plant is handled
  through its cyclic reformulation, an LTI system of N n states whose optimal controller is
  itself cyclic, i.e. periodic (Bittanti & Colaneri 2009);
* closed-loop H-infinity norms: the proved bracket of :func:`periodic.analysis.hinf.hinf_norm`
  (level set + bounded-real certificate); multipliers: :func:`periodic.analysis.floquet.floquet`.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from lmi import hinf_output_feedback
from lmi.design.hinf import HinfDesignResult, hinf_state_feedback
from lmi.errors import InaccurateSolveError, InfeasibleLMIError
from lmi.formulations.hinf_output_feedback import hinf_output_feedback_backoff_sdp, hinf_output_feedback_lmi
from periodic import DiscretePeriodicSystem
from periodic.analysis.floquet import floquet
from periodic.analysis.hinf import hinf_norm
from periodic.errors import InvalidArgumentError, SelfCheckError
from periodic.transforms.closed_loop import dynamic_output_feedback_loop
from test_lmi_hinf import generalized, riccati_optimal_gamma

#: Below the optimum no design may be returned (infeasibility certificate, or a numerical
#: stop on the nearly feasible problem: both typed refusals).
REFUSED = (InfeasibleLMIError, InaccurateSolveError)


def of_plant(rng, N, n, mw=3, m=1, py=2, pz=2, scale=0.8, d22=False):
    """Random generalized plant with D12 = [0; I], D21 = [0, 0.5 I] (regular problem)."""
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, mw)), rng.standard_normal((N, n, m))], axis=2)
    C = np.concatenate([rng.standard_normal((N, pz, n)), np.zeros((N, m, n)), rng.standard_normal((N, py, n))], axis=1)
    D = np.zeros((N, pz + m + py, mw + m))
    D[:, pz : pz + m, mw:] = np.eye(m)
    D[:, :pz, :mw] = 0.1 * rng.standard_normal((N, pz, mw))
    D[:, pz + m :, mw - py : mw] = 0.5 * np.eye(py)
    if d22:
        D[:, pz + m :, mw:] = rng.standard_normal((N, py, m))
    return DiscretePeriodicSystem(A, B, C, D, ncon=m, nmeas=py)


def state_feedback_part(p):
    """The same plant without measurements (u = K x)."""
    z = p.n_performance
    return DiscretePeriodicSystem(p.A, p.B, p.C[:, :z], p.D[:, :z], ncon=p.ncon)


def cyclic(p):
    """Cyclic reformulation: state (x_0..x_{N-1}), A_k in block (k+1, k); outputs block diagonal."""
    N = p.period

    def shift(M):
        r, c = M.shape[1:]
        out = np.zeros((N * r, N * c))
        for k in range(N):
            j = (k + 1) % N
            out[j * r : (j + 1) * r, k * c : (k + 1) * c] = M[k]
        return out

    diag = lambda M: sla.block_diag(*M)  # noqa: E731
    return (shift(p.A), shift(p.B1), shift(p.B2), diag(p.C1), diag(p.C2), diag(p.D11), diag(p.D12), diag(p.D21))


def game_riccati(A, B1, B2, C, D11, D12, gamma):
    """Stabilizing solution X >= 0 of the game DARE with the full-information inertia condition, or None."""
    B, D, mw = np.hstack([B1, B2]), np.hstack([D11, D12]), B1.shape[1]
    R = D.T @ D
    R[:mw, :mw] -= gamma**2 * np.eye(mw)
    try:
        X = sla.solve_discrete_are(A, B, C.T @ C, R, s=C.T @ D)
    except (np.linalg.LinAlgError, ValueError):
        return None
    F = -np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A + D.T @ C)
    if np.max(np.abs(np.linalg.eigvals(A + B @ F))) >= 1:
        return None
    X = 0.5 * (X + X.T)
    if np.linalg.eigvalsh(X)[0] < -1e-9 * max(1.0, np.abs(X).max()):
        return None
    M = R + B.T @ X @ B
    M22 = M[mw:, mw:]
    nabla = -(M[:mw, :mw] - M[:mw, mw:] @ np.linalg.solve(M22, M[mw:, :mw]))
    ok = np.linalg.eigvalsh(0.5 * (M22 + M22.T))[0] > 0 and np.linalg.eigvalsh(0.5 * (nabla + nabla.T))[0] > 0
    return X if ok else None


def two_riccati_ok(p, gamma) -> bool:
    """The output-feedback level test of the module docstring (cyclic reformulation)."""
    A, B1, B2, C1, C2, D11, D12, D21 = cyclic(p)
    X = game_riccati(A, B1, B2, C1, D11, D12, gamma)
    Y = None if X is None else game_riccati(A.T, C1.T, C2.T, B1.T, D11.T, D21.T, gamma)
    return Y is not None and np.max(np.abs(np.linalg.eigvals(X @ Y))) < gamma**2


def two_riccati_optimal_gamma(p, rtol=1e-10) -> float:
    lo, hi = 0.0, 1.0
    while not two_riccati_ok(p, hi):
        lo, hi = hi, 2 * hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if two_riccati_ok(p, mid) else (mid, hi)
    return hi


def full_information_optimal_gamma(p, rtol=1e-10) -> float:
    """Bisection on condition (i) alone: the full-information (u_k = F x_k + L w_k) optimum."""
    A, B1, B2, C1, _, D11, D12, _ = cyclic(p)
    ok = lambda g: game_riccati(A, B1, B2, C1, D11, D12, g) is not None  # noqa: E731
    lo, hi = 0.0, 1.0
    while not ok(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def with_measurement(sf, C2, D21):
    """A state-feedback plant of test_lmi_hinf given the measurement y = C2 x + D21 w."""
    N, py = sf.period, C2.shape[1]
    C = np.concatenate([sf.C, C2], axis=1)
    D = np.concatenate([sf.D, np.concatenate([D21, np.zeros((N, py, sf.ncon))], axis=2)], axis=1)
    return DiscretePeriodicSystem(sf.A, sf.B, C, D, ncon=sf.ncon, nmeas=py)


def check_certified(res, plant):
    """The returned figures hold on the loop rebuilt here from the returned controller."""
    closed = dynamic_output_feedback_loop(plant, **res.controller)
    h = hinf_norm(closed)
    assert h.upper <= res.details["gamma_certified_against"] * (1 + 1e-4)
    assert h.lower <= res.hinf.upper * (1 + 1e-9) and res.hinf.lower <= h.upper * (1 + 1e-9)
    assert floquet(closed).stable and res.certificate.stable
    assert res.details["factor_condition"] <= 1e6
    return closed


def test_full_state_measured_equals_state_feedback():
    """(1) C2 = I, D21 = 0: the optimum = state-feedback LMI optimum = game-Riccati bisection, to 1e-6."""
    sf = generalized(np.random.default_rng(104), 4, 3)
    N, n, mw = sf.period, sf.n_states, sf.n_disturbances
    plant = with_measurement(sf, np.broadcast_to(np.eye(n), (N, n, n)), np.zeros((N, n, mw)))
    ref = riccati_optimal_gamma(sf)
    res = hinf_output_feedback(plant)
    g = res.details["lmi_gamma"]
    assert abs(g - ref) <= 1e-6 * ref
    assert abs(hinf_state_feedback(sf).details["lmi_gamma"] - ref) <= 1e-6 * ref
    check_certified(res, plant)
    assert ref * (1 - 1e-6) <= res.hinf.lower  # no controller beats the optimum


def test_full_information_measured_beats_state_feedback():
    """y = (x, w): the optimum = full-information game-Riccati bisection, below state feedback.

    In discrete time u_k = D_c y_k may use w_k, so output feedback is bounded below by the
    full-information optimum, not by the state-feedback one (Stoorvogel 1992).  The problem
    is singular (x measured without noise, D21 rank deficient): Clarabel stops at reduced
    accuracy ("almost solved") about 1e-4 above the infimum, hence the one-sided 1e-3, and
    the closed loops within 1e-3 of it are so close to the bounded-real boundary that the
    proved upper bound of ``hinf_norm`` may not verify (NumPy 1.26 / SciPy 1.11): backoff 1e-2.
    """
    sf = generalized(np.random.default_rng(104), 4, 3)
    N, n, mw = sf.period, sf.n_states, sf.n_disturbances
    C2 = np.concatenate([np.broadcast_to(np.eye(n), (N, n, n)), np.zeros((N, mw, n))], axis=1)
    D21 = np.concatenate([np.zeros((N, n, mw)), np.broadcast_to(np.eye(mw), (N, mw, mw))], axis=1)
    plant = with_measurement(sf, C2, D21)
    fi, sf_ref = full_information_optimal_gamma(plant), riccati_optimal_gamma(sf)
    assert fi < sf_ref * (1 - 1e-3)  # the plant separates the two problems
    res = hinf_output_feedback(plant, backoff=1e-2)
    g = res.details["lmi_gamma"]
    assert fi * (1 - 1e-6) <= g <= fi * (1 + 1e-3) and g < sf_ref * (1 - 1e-3)
    check_certified(res, plant)
    assert res.hinf.upper < sf_ref  # a certified controller beats every state feedback


def test_lti_plant_periodic_controller_does_not_help():
    """(2) LTI plant as N = 1 and N = 3: same optimum (Khargonekar, Poolla & Tannenbaum 1985),
    equal to the LTI two-Riccati bisection, to 1e-6."""
    lti = of_plant(np.random.default_rng(23), 1, 3)
    tile = lambda M: np.repeat(M, 3, axis=0)  # noqa: E731
    p3 = DiscretePeriodicSystem(tile(lti.A), tile(lti.B), tile(lti.C), tile(lti.D), ncon=lti.ncon, nmeas=lti.nmeas)
    ref = two_riccati_optimal_gamma(lti)
    r1, r3 = hinf_output_feedback(lti), hinf_output_feedback(p3)
    assert abs(r1.details["lmi_gamma"] - ref) <= 1e-6 * ref
    assert abs(r3.details["lmi_gamma"] - ref) <= 1e-6 * ref
    check_certified(r1, lti)
    check_certified(r3, p3)


def test_random_periodic_plant():
    """(3) N = 4, n = 4: = cyclic two-Riccati value (1e-6); certified <= gamma, stable; >= full-information
    optimum (theorem) and here >= the state-feedback LMI optimum."""
    plant = of_plant(np.random.default_rng(5), 4, 4)
    res = hinf_output_feedback(plant)
    assert isinstance(res, HinfDesignResult) and res.method == "hinf"
    g = res.details["lmi_gamma"]
    check_certified(res, plant)
    assert res.hinf.upper <= res.details["gamma_certified_against"] * (1 + 1e-4)
    ref = two_riccati_optimal_gamma(plant)
    assert abs(g - ref) <= 1e-6 * ref
    # lower bounds: full information (a theorem) and, for this plant, state feedback (every
    # measurement is noisy; in discrete time not a theorem, see the full-information test)
    fi = full_information_optimal_gamma(plant)
    sf = hinf_state_feedback(state_feedback_part(plant)).details["lmi_gamma"]
    assert fi <= sf * (1 + 1e-6) and fi <= g * (1 + 1e-6)
    assert g >= sf * (1 + 1e-5)
    doc = res.to_dict()
    assert doc["hinf_closed_loop"]["upper"] == res.hinf.upper


def test_d22_handled_by_loop_transformation():
    """D22 != 0: the transformed controller on the plant with D22 has the closed-loop norm of the
    design for D22 = 0 (exact loop transformation; both brackets by hinf_norm on different loops),
    while the untransformed controller on it does not."""
    rng = np.random.default_rng(8)
    with_d22 = of_plant(rng, 3, 3, d22=True)
    D = with_d22.D.copy()
    D[:, with_d22.n_performance :, with_d22.n_disturbances :] = 0.0
    without = DiscretePeriodicSystem(with_d22.A, with_d22.B, with_d22.C, D, ncon=1, nmeas=2)
    a, b = hinf_output_feedback(with_d22), hinf_output_feedback(without)
    check_certified(a, with_d22)
    assert abs(a.hinf.upper - b.hinf.upper) <= 1e-6 * b.hinf.upper
    wrong = dynamic_output_feedback_loop(with_d22, **b.controller)
    h = hinf_norm(wrong)
    assert not (abs(h.upper - b.hinf.upper) <= 1e-3 * b.hinf.upper)


def test_multiplier_region_active_and_met():
    """(4) |mu| <= r: met on the rebuilt loop (periodic Schur), violated by the unconstrained design, gamma rises."""
    plant = of_plant(np.random.default_rng(3), 4, 3, scale=1.2)
    free = hinf_output_feedback(plant)
    rho_free = free.certificate.spectral_radius
    r = 0.5 * rho_free
    res = hinf_output_feedback(plant, max_multiplier=r)
    closed = check_certified(res, plant)
    rho = floquet(closed).spectral_radius
    assert rho <= r * (1 + 1e-6) < rho_free
    assert res.details["lmi_gamma"] > free.details["lmi_gamma"] * (1 + 1e-4)  # the constraint binds


def test_back_off_conditions_the_controller():
    """A factor condition above max_condition: the margin SDP at (1 + backoff) gamma* gives a better
    conditioned controller whose certified norm (proved bracket) lies in [gamma*, (1 + backoff) gamma*]."""
    plant = of_plant(np.random.default_rng(11), 3, 3)
    res = hinf_output_feedback(plant, backoff=1e-4, max_condition=1e4)
    g = res.details["lmi_gamma"]
    assert res.details["backed_off"]
    assert res.details["factor_condition"] <= 1e4 < res.details["factor_condition_first_solve"]
    assert g * (1 - 1e-6) <= res.hinf.lower <= res.hinf.upper <= g * (1 + 1e-4) * (1 + 1e-6)
    check_certified(res, plant)


def test_fixed_level_and_bad_input():
    """(5) gamma above the optimum: certified below it; below it: refused; bad arguments name themselves."""
    plant = of_plant(np.random.default_rng(11), 3, 3)
    opt = hinf_output_feedback(plant).details["lmi_gamma"]
    res = hinf_output_feedback(plant, gamma=1.05 * opt)
    assert res.details["gamma_fixed"] and res.hinf.upper <= 1.05 * opt * (1 + 1e-4)
    check_certified(res, plant)
    with pytest.raises(REFUSED):
        hinf_output_feedback(plant, gamma=0.98 * opt)
    with pytest.raises(SelfCheckError, match="ill conditioned"):  # factor condition >= 1 always
        hinf_output_feedback(plant, backoff=0.0, max_condition=1.0)
    for kwargs, name in [
        ({"gamma": -1.0}, "gamma"),
        ({"gamma": "x"}, "gamma"),
        ({"max_multiplier": 0.0}, "max_multiplier"),
        ({"backoff": -1e-3}, "backoff"),
        ({"max_condition": 0.0}, "max_condition"),
        ({"solver": "nope"}, "solver"),
    ]:
        with pytest.raises(InvalidArgumentError, match=name) as err:
            hinf_output_feedback(plant, **kwargs)
        assert err.value.argument == name
    no_w_no_z = DiscretePeriodicSystem(plant.A, plant.B2, plant.C2, ncon=1, nmeas=2)
    for bad in (state_feedback_part(plant), "plant", no_w_no_z):
        with pytest.raises(InvalidArgumentError) as err:
            hinf_output_feedback(bad)
        assert err.value.argument == "plant"
    lmi = hinf_output_feedback_lmi(plant)
    with pytest.raises(InvalidArgumentError, match="gamma_bound"):
        hinf_output_feedback_backoff_sdp(lmi, 1.0)


def test_lmis_are_congruent_to_the_closed_loop_conditions():
    """No solver: at the change of variables of any P_k > 0 and any controller, each LMI has the
    inertia of the closed-loop bounded-real (and region) matrix it is congruent to (Sylvester's law)."""
    rng = np.random.default_rng(31)
    plant = of_plant(rng, 3, 2)
    N, n, m, py = plant.period, plant.n_states, plant.ncon, plant.nmeas
    ctrl = {"Ac": rng.standard_normal((N, n, n)), "Bc": rng.standard_normal((N, n, py)),
            "Cc": rng.standard_normal((N, m, n)), "Dc": rng.standard_normal((N, m, py))}
    cl = dynamic_output_feedback_loop(plant, **ctrl)
    G = rng.standard_normal((N, 2 * n, 2 * n))
    P = G @ np.swapaxes(G, 1, 2) + 0.1 * np.eye(2 * n)
    Pi = np.linalg.inv(P)
    Y, Nf, X, M = P[:, :n, :n], P[:, :n, n:], Pi[:, :n, :n], Pi[:, :n, n:]
    gamma, r = 3.0, 0.7
    lmi = hinf_output_feedback_lmi(plant, gamma=gamma, max_multiplier=r)
    A, B2, C2 = plant.A, plant.B2, plant.C2
    values = {}
    for k in range(N):
        kp = (k + 1) % N
        Ac, Bc, Cc, Dc = (ctrl[c][k] for c in ("Ac", "Bc", "Cc", "Dc"))
        values[lmi.X[k]], values[lmi.Y[k]], values[lmi.Dh[k]] = X[k], Y[k], Dc
        values[lmi.Bh[k]] = Nf[kp] @ Bc + Y[kp] @ B2[k] @ Dc
        values[lmi.Ch[k]] = Cc @ M[k].T + Dc @ C2[k] @ X[k]
        values[lmi.Ah[k]] = (Nf[kp] @ Ac @ M[k].T + Nf[kp] @ Bc @ C2[k] @ X[k] + Y[kp] @ B2[k] @ Cc @ M[k].T
                             + Y[kp] @ (A[k] + B2[k] @ Dc @ C2[k]) @ X[k])

    def negatives(F):
        return int(np.sum(np.linalg.eigvalsh(F) < 0))

    counts = []
    for k in range(N):
        kp = (k + 1) % N
        Acl, Bcl, Ccl, Dcl = cl.A[k], cl.B[k], cl.C[k], cl.D[k]
        mw, pz = Bcl.shape[1], Ccl.shape[0]
        brl = np.block([
            [P[k], np.zeros((2 * n, mw)), Acl.T @ P[kp], Ccl.T],
            [np.zeros((mw, 2 * n)), gamma**2 * np.eye(mw), Bcl.T @ P[kp], Dcl.T],
            [P[kp] @ Acl, P[kp] @ Bcl, P[kp], np.zeros((2 * n, pz))],
            [Ccl, Dcl, np.zeros((pz, 2 * n)), np.eye(pz)],
        ])
        region = np.block([[r ** (2 / N) * P[k], Acl.T @ P[kp]], [P[kp] @ Acl, P[kp]]])
        # the compressed z block has fewer rows: zero eigenvalues are not counted as negative
        counts.append((negatives(brl), negatives(region)))
    lmis = lmi.sdp.lmis
    got = [(negatives(lmis[k].matrix(values)), negatives(lmis[N + k].matrix(values))) for k in range(N)]
    assert got == counts
    assert any(c[0] > 0 for c in counts) and any(c[1] > 0 for c in counts)  # the check is not vacuous
