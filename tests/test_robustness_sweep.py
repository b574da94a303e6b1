"""``pstudio sweep``: the JSON contract, the Camino & Santos 2018 finding, chunked/resumable runs, executors."""

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest
import xarray as xr

from periodic.analysis.floquet import floquet
from plants import mathieu
from robustness.controller import StateFeedbackGain
from robustness.grid import TensorGrid, parse_axis
from robustness.sweep import SweepSpec, run_sweep
from test_robustness_support import nominal_design, nominal_gain, pstudio, subprocess_command

ROTOR = "plants.rotor_blade:system"
ROTOR_MODEL = "plants.rotor_blade:mechanical_model"


def _rotor_spec(names=("alpha", "beta")):
    return SweepSpec(ROTOR, names, nominal_gain(), mechanical=ROTOR_MODEL)


def test_camino_santos_grid_reproduces_the_unstable_band(tmp_path, capsys):
    """Camino & Santos 2018, Figs 5-7: unstable near alpha = 40 at low damping, the band shrinks as beta grows."""
    out = tmp_path / "sweep"
    code = pstudio([
        "sweep", "rotor-blade", "--grid", "alpha=0.001:70:15", "--grid", "beta=0:15:11",
        "--design", str(nominal_design()), "--out", str(out), "--workers", "1", "--json",
    ])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads(captured.out)
    assert set(doc) >= {"grid", "spectral_radius", "unstable_fraction", "files"}
    alpha, beta = np.array(doc["grid"]["alpha"]), np.array(doc["grid"]["beta"])
    gamma = np.array(doc["spectral_radius"])
    assert gamma.shape == (15, 11) and alpha[0] == 0.001 and beta[-1] == 15.0
    assert doc["unstable_fraction"] == pytest.approx(np.mean(gamma >= 1))
    unstable = gamma >= 1.0
    # stable for small alpha at any damping (Fig. 5) and for alpha <= 30 or >= 55
    assert not unstable[(alpha <= 30) | (alpha >= 55)].any()
    # at beta = 0 the unstable alphas form one band containing 35..50
    band0 = alpha[unstable[:, 0]]
    assert band0.min() == pytest.approx(35.0005, abs=1e-3) and band0.max() == pytest.approx(50.0003, abs=1e-3)
    # the band shrinks as beta grows and is gone at beta = 15
    widths = unstable.sum(axis=0)
    assert widths[0] == 4 and np.all(np.diff(widths) <= 0) and widths[-1] == 0
    # files: dataset with labelled coordinates, manifest, the three figures
    for f in doc["files"]:
        assert os.path.getsize(f) > 0
    ds = xr.load_dataset(out / "sweep.nc", engine="h5netcdf")
    np.testing.assert_array_equal(ds["spectral_radius"].values, gamma)
    np.testing.assert_array_equal(ds["alpha"].values, alpha)
    assert ds["multipliers_real"].dims == ("alpha", "beta", "multiplier") and ds.sizes["multiplier"] == 12
    assert {"gamma_surface.png", "stability_region.png", "gamma_zoom.png"} <= {os.path.basename(f) for f in doc["files"]}
    assert bool(ds["converged"].all())


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["sweep", "rotor-blade", "--grid", "alpha=1:2"], "NAME=LO:HI:COUNT"),
        (["sweep", "rotor-blade", "--grid", "alpha=2:1:3"], "LO must not exceed HI"),
        (["sweep", "rotor-blade", "--grid", "gamma=1:2:2"], "no parameter 'gamma'"),
        (["sweep", "rotor-blade", "--grid", "alpha=1:2:2", "--grid", "alpha=1:2:2"], "more than once"),
        (["sweep", "rotor-blade"], "required"),
        (["sweep", "no-such-plant", "--grid", "a=1:2:2"], "unknown plant"),
        (["sweep", "rotor-blade", "--grid", "alpha=1:2:2", "--design", "missing.npz"], "no such file"),
        (["sweep", "rotor-blade", "--grid", "alpha=1:2:2", "--workers", "x"], "invalid int"),
    ],
)
def test_bad_sweep_input_is_one_error_line_exit_2(tmp_path, capsys, argv, fragment):
    code = pstudio([*argv, "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and fragment in lines[0]


def _chunk_state(folder):
    return {p.name: (p.stat().st_mtime_ns, p.stat().st_ino) for p in sorted((folder / "chunks").glob("chunk-*.npz"))}


def test_killed_sweep_resumes_to_the_uninterrupted_dataset(tmp_path):
    """SIGKILL after the first chunk file appears; --resume computes only the missing chunks."""
    grid_args = ["--grid", "alpha=log:0.01:70:12", "--grid", "beta=0:15:6", "--chunk-size", "3"]
    common = ["sweep", "rotor-blade", *grid_args, "--design", str(nominal_design()), "--workers", "1", "--no-progress"]
    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        subprocess_command(*common, "--out", str(killed)),
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )
    deadline = time.monotonic() + 60
    try:
        while not list((killed / "chunks").glob("chunk-*.npz")):
            assert proc.poll() is None, "the sweep ended before it could be interrupted"
            assert time.monotonic() < deadline, "no chunk was written"
            time.sleep(0.01)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    before = _chunk_state(killed)
    n_chunks = json.loads((killed / "manifest.json").read_text())["n_chunks"]
    assert 1 <= len(before) < n_chunks == 24

    # without --resume the unfinished run is refused, not overwritten
    with pytest.raises(Exception, match="unfinished run"):
        run_sweep(_rotor_spec(), _grid("alpha=log:0.01:70:12", "beta=0:15:6"), killed, chunk_size=3, workers=1)

    spec = _rotor_spec()
    grid = _grid("alpha=log:0.01:70:12", "beta=0:15:6")
    resumed = run_sweep(spec, grid, killed, chunk_size=3, workers=1, resume=True, progress=False)
    finished_before = sorted(int(name[6:12]) for name in before)
    assert resumed.reused == finished_before
    assert sorted(resumed.computed) == sorted(set(range(n_chunks)) - set(finished_before))
    after = _chunk_state(killed)
    assert {k: after[k] for k in before} == before  # no finished chunk was rewritten

    full = run_sweep(spec, grid, tmp_path / "full", chunk_size=3, workers=1, progress=False)
    xr.testing.assert_identical(resumed.dataset, full.dataset)
    xr.testing.assert_identical(
        xr.load_dataset(resumed.path, engine="h5netcdf"), xr.load_dataset(full.path, engine="h5netcdf")
    )

    # resuming with another grid is refused
    with pytest.raises(Exception, match="different run"):
        run_sweep(spec, _grid("alpha=1:2:2", "beta=0:1:2"), killed, chunk_size=3, workers=1, resume=True)


def _grid(*axes):
    return TensorGrid(tuple(parse_axis(a) for a in axes))


def test_process_pool_and_dask_local_cluster_give_the_serial_result(tmp_path):
    """Local processes and a two-worker Dask LocalCluster on 127.0.0.1 reproduce the serial run."""
    spec = _rotor_spec()
    grid = _grid("alpha=20:50:3", "beta=0:10:2")
    serial = run_sweep(spec, grid, tmp_path / "serial", chunk_size=2, workers=1, progress=False)
    pool = run_sweep(spec, grid, tmp_path / "pool", chunk_size=2, workers=2, progress=False)
    dask = run_sweep(spec, grid, tmp_path / "dask", chunk_size=2, workers=2, dask="local", progress=False)
    assert "2 local processes" in pool.executor and "LocalCluster" in dask.executor
    xr.testing.assert_identical(serial.dataset, pool.dataset)
    xr.testing.assert_identical(serial.dataset, dask.dataset)


def test_per_point_path_on_a_generic_plant(tmp_path):
    """Mathieu oscillator (module:function plant) over a tensor grid, checked point by point."""
    from periodic.design.h2_feedback import h2_state_feedback

    design = h2_state_feedback(mathieu.system())
    gain = StateFeedbackGain(design.controller["K"], mathieu.PERIOD, "continuous", "mathieu nominal")
    spec = SweepSpec("plants.mathieu:system", ("q", "damping"), gain, fixed=(("a", 1.0),), h2=True)
    grid = _grid("q=0:0.6:3", "damping=0:0.2:2")
    res = run_sweep(spec, grid, tmp_path / "m", chunk_size=4, workers=1, progress=False)
    ds = res.dataset
    assert ds["spectral_radius"].dims == ("q", "damping")
    for q in grid.axes[0].values:
        for c in grid.axes[1].values:
            closed = gain.closed_loop(mathieu.system(a=1.0, q=q, damping=c))
            ref = floquet(closed)
            got = ds["spectral_radius"].sel(q=q, damping=c).item()
            assert got == pytest.approx(ref.spectral_radius, rel=1e-10)
    nominal = ds["h2_norm"].sel(q=0.2, damping=0.1, method="nearest")
    assert np.all(np.isfinite(ds["h2_norm"].values[ds["stable"].values]))
    assert float(nominal) > 0


def test_mechanical_and_per_point_paths_agree(tmp_path):
    grid = _grid("alpha=0.5:2:2", "beta=0.5:3:2")
    fast = run_sweep(_rotor_spec(), grid, tmp_path / "fast", workers=1, progress=False).dataset
    slow_spec = SweepSpec(ROTOR, ("alpha", "beta"), nominal_gain())
    slow = run_sweep(slow_spec, grid, tmp_path / "slow", workers=1, progress=False).dataset
    np.testing.assert_allclose(fast["spectral_radius"], slow["spectral_radius"], rtol=1e-9)


def test_errors_inside_workers_keep_the_error_contract(tmp_path, capsys):
    """An InvalidArgumentError raised while evaluating a chunk is still one error line, exit 2."""
    import pickle

    from periodic import InvalidArgumentError
    from robustness.sweep import _WorkerArgumentError

    wrapped = pickle.loads(pickle.dumps(_WorkerArgumentError("alpha", "must be positive")))
    assert isinstance(wrapped.original(), InvalidArgumentError) and str(wrapped.original()) == "alpha: must be positive"
    code = pstudio([
        "sweep", "rotor-blade", "--grid", "alpha=0:1:2", "--design", str(nominal_design()),
        "--workers", "1", "--out", str(tmp_path), "--no-progress",
    ])
    out, err = capsys.readouterr()
    assert code == 2 and err.strip().splitlines() == ["error: alpha: mass scalings must be finite and positive, damping scalings finite"]
