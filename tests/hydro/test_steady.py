"""Nonlinear hydrodynamics (grainflow.hydro): the transport model linearises to the
kinetic theory's reference state, conservation laws, the elastic (barometric) limit,
the weak-potential limit against the perturbative theory, grid convergence, failures."""

import math

import numpy as np
import pytest
import xarray as xr

from grainflow.errors import GrainflowInputError
from grainflow.grids import sample_potential
from grainflow.hydro import ConservativeForm, DeltaTransport, SolverError, State, initial_state, steady_state
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.periodic import two_mode_potential, two_mode_ukin

MODEL = DeltaModel(0.85, 0.1643, 0.028)
BOX = (120.0, 30.0)


def test_local_transport_linearises_to_the_reference_state():
    tm, ref = DeltaTransport(MODEL), MODEL.reference_state()
    n0, T0, h = ref.n0, ref.T0, 1e-6
    d = lambda f, dn, dT: (f(n0 + dn * n0 * h, T0 + dT * T0 * h) - f(n0 - dn * n0 * h, T0 - dT * T0 * h)) / (2 * h)  # noqa: E731
    assert d(tm.p, 1, 0) / n0 == pytest.approx(ref.p_n, rel=1e-8)
    assert d(tm.p, 0, 1) / T0 == pytest.approx(ref.p_T, rel=1e-8)
    assert d(tm.G, 0, 1) / T0 == pytest.approx(ref.G_T, rel=1e-6)
    assert abs(d(tm.G, 1, 0) / n0) < 1e-12  # G_n = 0: G is proportional to n and vanishes at T0
    assert tm.G(n0, T0) == pytest.approx(0.0, abs=1e-14)
    for name, value in (("eta", ref.eta0), ("kappa", ref.kappa0), ("mu", ref.mu0)):
        assert getattr(tm, name)(n0, T0) == pytest.approx(value, rel=1e-12), name
    # the local G_T* equals the closed form at T0 (zeta* = 0 there)
    assert tm.G_T_star(T0) * MODEL._rate(n0, T0) == pytest.approx(MODEL.G_T, rel=1e-12)
    # vectorised over arrays
    n = np.full((3, 2), n0)
    assert tm.mu(n, np.full((3, 2), T0)).shape == (3, 2)


def test_one_step_conserves_mass_and_changes_momentum_by_the_force():
    rng = np.random.default_rng(3)
    shape = (16, 8)
    W = sample_potential(lambda x, y: 0.3 * np.cos(2 * np.pi * x / BOX[0] + 0.4) * np.sin(2 * np.pi * y / BOX[1])
                         + 0.2 * np.sin(4 * np.pi * x / BOX[0]), BOX, shape)
    solver = ConservativeForm(W, BOX, MODEL, shape)
    st = initial_state(W, solver.tm, 0.028, MODEL.steady_temperature)
    st = State(*(solver.sp.project(f) for f in (st.n * (1 + 0.05 * rng.standard_normal(shape)),
                                                  0.01 * rng.standard_normal(shape), 0.01 * rng.standard_normal(shape),
                                                  st.T * (1 + 0.02 * rng.standard_normal(shape)))))
    explicit, coeffs = solver.rhs(st)
    dt = 0.3
    new = solver.step(st, dt, explicit, coeffs, 1e-13)
    assert new.n.sum() == pytest.approx(st.n.sum(), rel=1e-14)
    # total momentum changes by dt x (-sum n grad W) exactly: the fluxes are divergences
    force = [-float(np.sum(solver.sp.to_fine(solver.sp.fwd(st.n)) * g)) * st.n.size / g.size
             for g in (solver.dWx_f, solver.dWy_f)]
    for j_new, j_old, f in ((new.jx, st.jx, force[0]), (new.jy, st.jy, force[1])):
        assert j_new.sum() - j_old.sum() == pytest.approx(dt * f, rel=1e-9, abs=1e-15)


class ElasticGas:
    """An elastic gas: no energy source (G = 0), no mu term: it must come to rest in the
    isothermal barometric profile, for any W."""
    mass = 1.0

    @staticmethod
    def p(n, T):
        return n * T

    @staticmethod
    def G(n, T):
        return 0.0 * n

    @staticmethod
    def eta(n, T):
        return 0.3 * np.sqrt(T) + 0 * n

    @staticmethod
    def kappa(n, T):
        return 1.0 * np.sqrt(T) + 0 * n

    @staticmethod
    def mu(n, T):
        return 0.0 * n


def test_elastic_limit_is_the_barometric_profile_at_rest():
    # a potential whose Boltzmann factor exp(-W/T) the grid resolves to round-off
    # (a coarser grid drops its Nyquist modes, and the discrete static balance then
    # leaves a spurious flow of the size of the dropped modes)
    box, shape = (40.0, 20.0), (32, 16)
    W = lambda x, y: 0.3 * np.cos(2 * np.pi * x / 40) * (1 + 0.5 * np.sin(2 * np.pi * y / 20)) + 0.2 * np.sin(2 * np.pi * y / 20)  # noqa: E731
    x = np.arange(shape[0]) * box[0] / shape[0]
    y = np.arange(shape[1]) * box[1] / shape[1]
    dims = ("x", "y")
    start = xr.Dataset({"n": (dims, np.full(shape, 0.05)), "ux": (dims, np.zeros(shape)),
                        "uy": (dims, np.zeros(shape)), "T": (dims, np.full(shape, 1.0))},
                       coords={"x": x, "y": y})
    # marching: with G = 0 every temperature level is steady (energy is conserved), a
    # neutral direction that Newton does not like
    ds = steady_state(W, box, ElasticGas(), n0=0.05, shape=shape, tol=1e-10, initial=start, method="march")
    assert ds.attrs["converged"] == 1
    assert np.abs(ds["ux"]).max() < 1e-8 and np.abs(ds["uy"]).max() < 1e-8
    T = ds["T"].values
    assert T.max() - T.min() < 1e-8
    Wv = sample_potential(W, box, shape)
    ratio = ds["n"].values / np.exp(-Wv / T.mean())
    assert ratio.max() / ratio.min() - 1 < 1e-7
    assert ds["n"].values.mean() == pytest.approx(0.05, rel=1e-13)  # mass conserved


def test_weak_potential_approaches_the_perturbative_flow_with_an_order_w0_squared_correction():
    w0s = np.array([0.05, 0.1, 0.2])
    gaps = []
    for w0 in w0s:
        ds = steady_state(two_mode_potential(BOX, w0), BOX, MODEL, n0=0.028, shape=(32, 8), tol=1e-12)
        pert = two_mode_ukin(*BOX, MODEL.xi, MODEL.gamma, MODEL.eta0, w0)
        gaps.append(1 - ds.attrs["u_kin"] / pert)
    slope = np.polyfit(np.log(w0s), np.log(gaps), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.1)
    assert gaps[0] < 1.5e-3  # measured 9.4e-4 at W0 = 0.05


def test_too_symmetric_square_box_flow_vanishes_faster_than_w0_squared():
    w0s = np.array([0.1, 0.2])
    u = [steady_state(two_mode_potential((30.0, 30.0), w), (30.0, 30.0), MODEL, n0=0.028, shape=(16, 16),
                      tol=1e-13).attrs["u_kin"] for w in w0s]
    slope = math.log(u[1] / u[0]) / math.log(2)
    assert slope > 2.5  # measured 2.93
    assert u[0] < 1e-2 * two_mode_ukin(*BOX, MODEL.xi, MODEL.gamma, MODEL.eta0, 0.1)


def test_grid_convergence():
    W = two_mode_potential(BOX, 0.5)
    a = steady_state(W, BOX, MODEL, n0=0.028, shape=(32, 16), tol=1e-11).attrs["u_kin"]
    b = steady_state(W, BOX, MODEL, n0=0.028, shape=(64, 32), tol=1e-11).attrs["u_kin"]
    assert abs(b / a - 1) < 1e-4  # measured 1e-8


def test_failures_keep_the_last_state_and_the_history(tmp_path):
    W = two_mode_potential(BOX, 0.3)
    ckpt = tmp_path / "hydro.npz"
    with pytest.raises(SolverError, match="no steady state within t_max") as info:
        steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), t_max=5.0, method="march", checkpoint=ckpt,
                     checkpoint_every=0.0)
    res = info.value.result
    assert res is not None and res.attrs["converged"] == 0 and res["residual"].size > 3
    assert ckpt.exists()
    # resuming from the checkpoint continues the march (time does not restart at 0)
    with pytest.raises(SolverError) as again:
        steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), t_max=8.0, method="march", checkpoint=ckpt)
    assert again.value.result.attrs["time"] == pytest.approx(8.0)
    assert again.value.result["residual"].size > res["residual"].size
    with pytest.raises(SolverError, match="left the physical domain|NaN"):
        steady_state(two_mode_potential(BOX, 2.0), BOX, MODEL, n0=0.028, shape=(16, 8), cfl=1.0, method="march")
    with pytest.raises(GrainflowInputError, match="cfl"):  # beyond any explicit advection's reach: refused
        steady_state(two_mode_potential(BOX, 2.0), BOX, MODEL, n0=0.028, shape=(16, 8), cfl=20.0, method="march")
    with pytest.raises(GrainflowInputError, match="shape"):
        steady_state(W, BOX, MODEL, n0=0.028, shape=(15, 8))
    with pytest.raises(GrainflowInputError, match="callable p"):
        steady_state(W, BOX, object(), n0=0.028, shape=(16, 8))


def test_hydro_cli(tmp_path):
    import json

    from typer.testing import CliRunner

    from grainflow.cli import app
    runner = CliRunner()
    out = tmp_path / "steady.nc"
    r = runner.invoke(app, ["hydro", "--w0", "0.3", "--nx", "16", "--ny", "8", "--out", str(out),
                            "--plot", str(tmp_path / "flow.png"), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert {"u_kin", "density_contrast", "reynolds", "mach", "residual", "steps", "wall_seconds"} <= d.keys()
    assert d["converged"] and d["u_kin"] == pytest.approx(d["u_kin_perturbative"], rel=0.05)
    ds = xr.open_dataset(out)
    assert {"n", "ux", "uy", "T", "p", "qx", "qy", "vorticity", "residual"} <= set(ds.variables)
    ds.close()
    r = runner.invoke(app, ["hydro", "scan", "--w0", "0.05:0.2:3", "--nx", "16", "--ny", "8", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert len(d["u_kin_nonlinear"]) == 3 and all(0.9 < x < 1.0 for x in d["ratio"])
    r = runner.invoke(app, ["hydro", "scan", "--w0", "bad"])
    assert r.exit_code == 2 and "START:STOP:COUNT" in r.output


# --- the Newton solver (log form, pseudo-transient continuation) -------------------------

U_KIN_PAPER_CASE_256 = 3.08956947e-4  # W0 = 2, Lx/Ly = 4, 256 x 64 (measured, 165 s)


def test_paper_case_w0_2_converges_and_is_grid_converged():
    # the paper's own case: density contrast e^8.5, where marching and the conservative
    # Newton stalled (residual 3e-4); the log form converges quadratically
    ds = steady_state(two_mode_potential(BOX, 2.0), BOX, MODEL, n0=0.028, shape=(96, 24))
    assert ds.attrs["converged"] == 1 and ds.attrs["final_residual"] < 1e-8
    assert ds.attrs["steps"] < 40
    n = ds["n"].values
    assert n.mean() == pytest.approx(0.028, rel=1e-13)  # the mass row pins the total mass
    assert n.max() / n.min() > 4000  # measured 1.1e4: the sparse cells are resolved, not clipped
    assert ds.attrs["u_kin"] == pytest.approx(U_KIN_PAPER_CASE_256, rel=1e-5)  # measured 3.5e-7
    # steady state: the external force on the whole fluid vanishes (total momentum is constant)
    W = sample_potential(two_mode_potential(BOX, 2.0), BOX, (96, 24))
    solver = ConservativeForm(W, BOX, MODEL, (96, 24))
    for d in (solver.sp.dx, solver.sp.dy):
        dW = solver.sp.inv(d(solver.sp.fwd(W)))
        assert abs(np.mean(n * dW)) < 1e-8 * np.mean(n * np.abs(dW))
    # nonlinear flow at W0 = 2 is well below the O(W0^2) theory (measured 0.434 of it)
    pert = two_mode_ukin(*BOX, MODEL.xi, MODEL.gamma, MODEL.eta0, 2.0)
    assert 0.3 < ds.attrs["u_kin"] / pert < 0.6


def test_newton_agrees_with_the_conservative_march():
    # two discretisations (log form on 2/3 of the modes vs conservative n, j, T on all)
    # and two solvers (Newton vs time marching): the same steady state
    W = two_mode_potential(BOX, 0.3)
    a = steady_state(W, BOX, MODEL, n0=0.028, shape=(32, 16), tol=1e-10)
    b = steady_state(W, BOX, MODEL, n0=0.028, shape=(32, 16), tol=1e-9, method="march")
    assert a.attrs["u_kin"] == pytest.approx(b.attrs["u_kin"], rel=1e-6)  # measured 5e-8
    assert float(np.abs(a["n"] - b["n"]).max()) < 1e-6 * 0.028
    assert float(np.abs(a["T"] - b["T"]).max()) < 1e-6


def test_mass_scaling():
    # m -> 2m with Delta -> Delta/sqrt(2) leaves T_st, Delta* and every profile unchanged
    # and slows every velocity by sqrt(2): a check of where the mass enters
    W = two_mode_potential(BOX, 0.5)
    one = steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), tol=1e-11)
    two = steady_state(W, BOX, DeltaModel(0.85, 0.1643 / math.sqrt(2), 0.028, mass=2.0), n0=0.028,
                       shape=(16, 8), tol=1e-11)
    assert two.attrs["u_kin"] * math.sqrt(2) == pytest.approx(one.attrs["u_kin"], rel=1e-6)
    assert float(np.abs(two["n"] - one["n"]).max()) < 1e-8
    assert float(np.abs(two["T"] - one["T"]).max()) < 1e-8


def test_newton_checkpoint_resumes_to_the_identical_state(tmp_path):
    W = two_mode_potential(BOX, 1.0)
    whole = steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), tol=1e-10)
    ckpt = tmp_path / "newton.npz"
    with pytest.raises(SolverError, match="no convergence in 3 Newton iterations") as info:
        steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), tol=1e-10, newton_maxiter=3, checkpoint=ckpt,
                     checkpoint_every=0.0, continuation=False)
    assert info.value.result.attrs["converged"] == 0 and info.value.result["residual"].size == 4
    resumed = steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), tol=1e-10, checkpoint=ckpt)
    assert resumed.attrs["steps"] == whole.attrs["steps"]
    for name in ("n", "ux", "uy", "T"):
        assert np.array_equal(resumed[name].values, whole[name].values), name
    assert np.array_equal(resumed["residual"].values, whole["residual"].values)
    with pytest.raises(GrainflowInputError, match="other method"):
        steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), checkpoint=ckpt, method="march")


@pytest.mark.slow  # two minutes: the default suite stays under ten
def test_continuation_in_the_amplitude_rescues_a_strong_potential():
    # W0 = 2.6: the hill holds n_max/n_min = 7.7e5 and the direct Newton from the
    # barometric start stalls; ramping W in (0.5 W, then W) converges
    W = two_mode_potential(BOX, 2.6)
    with pytest.raises(SolverError, match="stalled"):
        steady_state(W, BOX, MODEL, n0=0.028, shape=(64, 16), continuation=False)
    ds = steady_state(W, BOX, MODEL, n0=0.028, shape=(64, 16))
    assert ds.attrs["converged"] == 1 and list(ds.attrs["continuation"])[-1] == 1.0
    assert float(ds["n"].max() / ds["n"].min()) > 1e5
    # the flow keeps growing with W0, sublinearly: between W0 = 2 (3.09e-4) and W0^2 scaling
    assert 3.1e-4 < ds.attrs["u_kin"] < 3.09e-4 * (2.6 / 2) ** 2


def test_bad_initial_states_are_refused():
    W = two_mode_potential(BOX, 0.5)
    good = steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8))
    bad = good.copy(deep=True)
    bad["T"][0, 0] = -1.0
    with pytest.raises(GrainflowInputError, match="n > 0 and T > 0"):
        steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), initial=bad)
    with pytest.raises(GrainflowInputError, match="grid"):
        steady_state(W, BOX, MODEL, n0=0.028, shape=(32, 8), initial=good)
    # a converged state is its own steady state: Newton accepts it at once
    again = steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), initial=good)
    assert again.attrs["steps"] <= 1
    assert again.attrs["u_kin"] == pytest.approx(good.attrs["u_kin"], rel=1e-6)


def test_a_user_transport_model_gives_the_same_state_as_the_built_in_one():
    # any object with callables p, G, eta, kappa, mu of (n, T) and a mass (here the
    # Delta model's own functions, scalar-only, so the element-wise fallback is used)
    tm = DeltaTransport(MODEL)

    class UserModel:
        mass = 1.0
        T0 = MODEL.steady_temperature

        @staticmethod
        def p(n, T):
            return float(tm.p(float(n), float(T)))

        G = staticmethod(lambda n, T: float(tm.G(float(n), float(T))))
        eta = staticmethod(lambda n, T: float(tm.eta(float(n), float(T))))
        kappa = staticmethod(lambda n, T: float(tm.kappa(float(n), float(T))))
        mu = staticmethod(lambda n, T: float(tm.mu(float(n), float(T))))

    W = two_mode_potential(BOX, 0.5)
    built_in = steady_state(W, BOX, MODEL, n0=0.028, shape=(16, 8), tol=1e-11)
    user = steady_state(W, BOX, UserModel(), n0=0.028, shape=(16, 8), tol=1e-11)
    assert user.attrs["u_kin"] == pytest.approx(built_in.attrs["u_kin"], rel=1e-9)
    assert float(np.abs(user["T"] - built_in["T"]).max()) < 1e-10


def test_the_continuation_stops_when_it_cannot_reach_W_within_the_budget(monkeypatch):
    """The progress test behind the time budget: a ramp that reaches 1/16 of W in 20 (fake)
    seconds needs ~300 s more at that rate, beyond 100 s left: it stops, and says why."""
    import time

    from grainflow.hydro import continuation

    clock = [0.0]
    monkeypatch.setattr(time, "perf_counter", lambda: clock[0])

    def stage(lam, start):  # each stage costs 5 s; only lam <= 1/16 converges
        clock[0] += 5.0
        return (object(), True, "") if lam <= 1 / 16 + 1e-12 else (None, False, "too hard")
    y, lam_done, stages, reason = continuation.continue_in_amplitude(stage, time_left=100.0)
    assert lam_done == pytest.approx(1 / 16) and "progress test" in reason and clock[0] == 20.0
    # with no budget the same ramp runs on until its step in lam is too small
    clock[0] = 0.0
    _, lam_free, _, reason_free = continuation.continue_in_amplitude(stage)
    assert lam_free == pytest.approx(1 / 16) and "progress test" not in reason_free and clock[0] == 35.0
