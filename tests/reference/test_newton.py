"""Newton's XPBD and VBD adapters: every trap of `reference.newton_common` shown to matter
and handled, the float32 floor measured, XPBD's agreement with the verlet solver's xpbd
measured and explained (same algorithm, Jacobi passes and float32), VBD's springs."""

from __future__ import annotations

import csv
import importlib.metadata
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import verlet
from experiments.scenarios import make_scenario
from reference import SettingError, get_engine
from reference.newton_common import device_name, newton_library
from tests.reference.helpers import G, pendulum, stretched_rod

EPS32 = float(np.finfo(np.float32).eps)
XPBD, VBD, VERLET = get_engine("newton-xpbd"), get_engine("newton-vbd"), get_engine("verlet")


def newton_module():
    """Newton, imported the way the adapters import it (Warp quiet, no backward kernels)."""
    return newton_library()


def raw_gaps(builder, steps: int, dt: float) -> list[float]:
    """Step a raw two-particle Newton model with SolverXPBD: particle 1's x minus particle
    0's after each step."""
    newton = newton_module()
    model = builder.finalize(device="cpu")
    solver = newton.solvers.SolverXPBD(model, iterations=10)
    s0, s1, control = model.state(), model.state(), model.control()
    gaps = []
    for _ in range(steps):
        s0.clear_forces()
        solver.step(s0, s1, control, None, dt)
        s0, s1 = s1, s0
        q = s0.particle_q.numpy()
        gaps.append(float(q[1, 0] - q[0, 0]))
    return gaps


def test_gravity_is_the_models_vector_not_newtons_up_axis():
    # Newton's default: -9.81 along its up axis z, out of a planar model's plane
    np.testing.assert_allclose(newton_module().ModelBuilder().gravity, [0, 0, -G], rtol=1e-6)
    tr = XPBD.simulate(pendulum(60), 1 / 240, 240)
    # the planar pendulum swings in its plane, through the bottom (x = 0) within 1 s
    assert tr.positions.shape[-1] == 2 and tr.positions[:, 1, 0].min() < -0.5
    assert tr.settings["device"] == device_name() and tr.settings["precision"] == "float32"


def test_particles_do_not_touch():
    # two free particles 5 cm apart closing at 2 m/s, no gravity: they pass through
    two = verlet.Model(
        positions=[[0, 0], [0.05, 0]], masses=[1, 1], velocities=[[1, 0], [-1, 0]], gravity=[0, 0]
    )
    tr = XPBD.simulate(two, 1 / 240, 24)
    gap = tr.positions[:, 1, 0] - tr.positions[:, 0, 0]
    # exactly -2 m/s x 0.1 s later: 0.05 - 0.2 (float32: 1e-7 of 1 m)
    assert abs(gap[-1] + 0.15) < 1e-6
    # the trap: add_particle's default radius 0.1 m pushes them 2 radii apart at once, and
    # the contact flings them off (measured gap 3.65 m after 0.1 s)
    newton = newton_module()
    b = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_particle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
    b.add_particle((0.05, 0.0, 0.0), (-1.0, 0.0, 0.0), 1.0)
    assert b.particle_radius == [0.1, 0.1]
    gaps = raw_gaps(b, 24, 1 / 240)
    assert min(gaps) >= 0.2 - 1e-6 and gaps[-1] > 1.0


def test_rest_length_is_the_models():
    # a 1 m rod starting 1.2 m long: the hard XPBD spring pulls it to 1 m in one step
    tr = XPBD.simulate(stretched_rod(), 1 / 240, 1)
    assert abs(np.linalg.norm(tr.positions[1, 1] - tr.positions[1, 0]) - 1.0) < 4 * EPS32
    # the trap: add_spring measures the rest length from the positions (1.2 m)
    b = newton_module().ModelBuilder()
    b.add_particle((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    b.add_particle((0.0, -1.2, 0.0), (0.0, 0.0, 0.0), 1.0)
    b.add_spring(0, 1, 1e3, 0.0, 0.0)
    assert b.spring_rest_length == [pytest.approx(1.2)]


def test_speed_is_not_clamped():
    # 2e5 m/s, twice Newton's particle_max_velocity default of 1e5 m/s
    fast = verlet.Model(
        positions=[[0.0, 0.0]], masses=[1.0], velocities=[[2e5, 0.0]], gravity=[0, 0]
    )
    tr = XPBD.simulate(fast, 1e-6, 3)
    assert tr.velocities[-1, 0, 0] == pytest.approx(2e5, rel=4 * EPS32)
    assert newton_module().ModelBuilder().particle_max_velocity == 1e5


def test_wind_acts_on_every_step():
    # 0.5 N on 0.25 kg, no gravity: semi-implicit Euler's x_k = a h^2 k (k + 1) / 2
    h, steps = 0.01, 100
    model = verlet.Model(positions=[[0.0, 0.0]], masses=[0.25], wind=[0.5, 0.0], gravity=[0, 0])
    tr = XPBD.simulate(model, h, steps)
    k = np.arange(steps + 1)
    # float32 rounding of a 1 m coordinate each step (measured 3.8e-6); bound 1e-5
    np.testing.assert_allclose(tr.positions[:, 0, 0], 2.0 * h * h * k * (k + 1) / 2, atol=1e-5)
    # the trap: a force set once in the first state acts on every other step (the two
    # states swap, and the second one's particle_f stays zero): half the push
    newton = newton_module()
    b = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
    b.add_particle((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.25, radius=0.0)
    b.add_particle((5.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.25, radius=0.0)  # a still reference
    m = b.finalize(device="cpu")
    solver = newton.solvers.SolverXPBD(m, iterations=1)
    s0, s1, control = m.state(), m.state(), m.control()
    s0.particle_f.assign(np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    for _ in range(steps):
        solver.step(s0, s1, control, None, h)
        s0, s1 = s1, s0
    once = float(s0.particle_q.numpy()[0, 0])
    assert 0.4 < once / tr.positions[-1, 0, 0] < 0.6


def test_drag_is_the_force_minus_m_drag_v():
    h, steps, drag = 0.01, 100, 0.8
    model = verlet.Model(
        positions=[[0.0, 0.0]], masses=[0.5], velocities=[[1.0, 0.0]], gravity=[0, 0], drag=drag
    )
    tr = XPBD.simulate(model, h, steps)
    # an explicit force from the substep's start velocity: v_k = v0 (1 - drag h)^k;
    # measured 1.0e-5 (float32: a velocity from two rounded positions), bound 5x
    k = np.arange(steps + 1)
    np.testing.assert_allclose(tr.velocities[:, 0, 0], (1 - drag * h) ** k, atol=5e-5)
    assert tr.settings["drag"].startswith("force -m drag v")


@pytest.mark.parametrize("dt", [1 / 240, 1 / 960], ids=["dt-1/240", "dt-1/960"])
def test_xpbd_on_one_rod_is_the_verlet_xpbd_to_its_float32_floor(dt):
    # one constraint: a Jacobi pass is a Gauss-Seidel sweep, so Newton's XPBD and the
    # verlet solver's (same first step: 'tutorial' from rest) differ by float32 alone
    steps = round(1 / dt)
    ours = VERLET.simulate(pendulum(60), dt, steps, method="xpbd", start="tutorial")
    tr = XPBD.simulate(pendulum(60), dt, steps)
    diff = float(np.abs(tr.positions - ours.positions).max())
    floor = tr.settings["float32_floor"]
    # the rounding twin measures that floor: measured diff / floor 1.13 at 1/240 s, 1.21 at
    # 1/960 s; a factor 3 either way
    assert floor / 3 < diff < 3 * floor
    # and it is no 1e-7: the velocity (x_new - x_old) / h divides each rounding by h
    # (measured 1.0e-4 m at 1/240 s, 2.3e-3 m at 1/960 s): finer steps, a higher floor
    assert diff > 1e-5 * (1 / 240) / dt


def test_xpbd_passes_are_jacobi():
    rope = make_scenario("rope").model
    compliant = verlet.Model(
        positions=rope.positions,
        masses=rope.masses,
        i=rope.i,
        j=rope.j,
        compliance=np.full(rope.constraint_count, 1e-4),
    )
    diff, floor = {}, {}
    for it in (10, 100):
        tr = XPBD.simulate(compliant, 1 / 240, 240, iterations=it)
        ours = VERLET.simulate(
            compliant, 1 / 240, 240, method="xpbd", iterations=it, start="tutorial"
        )
        diff[it] = float(np.abs(tr.positions - ours.positions).max())
        floor[it] = tr.settings["float32_floor"]
    # converged (100 passes) the two agree to the float32 floor (measured 4.3e-4 m against
    # a floor of 3.9e-4 m: 1.1x; bound 3x); at 10 passes Jacobi lags Gauss-Seidel (measured
    # 0.096 m, 2600x its floor; bound 100x)
    assert diff[100] < 3 * floor[100]
    assert diff[10] > 100 * floor[10]
    # on a net of hard springs the summed corrections overshoot: the cloth explodes at 2
    # passes (measured at 0.18 s), where 2 Gauss-Seidel sweeps hold it (strain 4.2 %)
    cloth = make_scenario("cloth").model
    assert XPBD.simulate(cloth, 1 / 240, 240, iterations=2).blew_up_at is not None
    held = VERLET.simulate(cloth, 1 / 240, 240, method="xpbd", iterations=2)
    assert cloth.strain(held.positions).max() < 0.1


def test_vbd_bob_hangs_by_the_springs_sag():
    # at rest on a spring of compliance c the bob hangs m g c low (Hooke); converged sweeps
    tr = VBD.simulate(
        verlet.chain([0.0], 1.0, 1.0), 1 / 240, 480, rigid_compliance=1e-4, iterations=50
    )
    sag = np.linalg.norm(tr.positions[-1, 1] - tr.positions[-1, 0]) - 1.0
    # measured 9.8109e-4 against 9.81e-4; float32 of 1 m is 1.2e-7
    assert sag == pytest.approx(1.0 * G * 1e-4, rel=1e-3)
    assert tr.settings["spring_ke"] == "1 / compliance; rigid constraints 10000.0 N/m"


def test_vbd_stiffer_springs_overshoot():
    # ke h^2 / m: 6 at 1e-4 m/N on the cloth (1/36 kg, 1/240 s), 600 at 1e-6
    cloth = make_scenario("cloth").model
    soft = VBD.simulate(cloth, 1 / 240, 240, rigid_compliance=1e-4)
    stiff = VBD.simulate(cloth, 1 / 240, 240, rigid_compliance=1e-6)
    # measured strain 2.0 % and 363 (the block descent's steps overshoot)
    assert cloth.strain(soft.positions).max() < 0.05
    assert cloth.strain(stiff.positions).max() > 1.0


@pytest.mark.parametrize(
    ("engine", "setting", "value", "message"),
    [
        (XPBD, "iterations", 0, "below the minimum 1"),
        (XPBD, "rigid_compliance", -1.0, "below the minimum 0"),
        (VBD, "rigid_compliance", 0.0, "below the minimum 1e-12"),
        (XPBD, "rounding_twin", "maybe", "not true or false"),
    ],
    ids=["xpbd-iterations-0", "xpbd-negative-compliance", "vbd-hard-constraint", "twin-bool"],
)
def test_bad_settings_are_refused(engine, setting, value, message):
    with pytest.raises(SettingError, match=f"{engine.name} setting {setting}: .*{message}"):
        engine.simulate(pendulum(10), 1 / 240, 1, **{setting: value})


def test_the_kernel_cache_is_warps_own(tmp_path: Path):
    # the first-compile lock lives in Warp's kernel cache folder, which WARP_CACHE_PATH sets
    code = (
        "from reference.newton_common import compile_lock\nwith compile_lock('probe'):\n    pass\n"
    )
    env = {**os.environ, "WARP_CACHE_PATH": str(tmp_path / "kernels")}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=Path(__file__).parents[2])
    # Warp keeps its kernels in a folder per version under that path
    assert [p.parent.parent for p in tmp_path.glob("kernels/*/verlet-bench-probe.lock")] == [
        tmp_path / "kernels"
    ]


def test_a_warm_up_over_a_warm_cache_neither_imports_newton_nor_loads_kernels(tmp_path: Path):
    # the test session's warm-up (tests/conftest.py) skips a cache that warm_up filled: its
    # marker names Newton's version and this adapter's source, in the cache Warp uses
    code = (
        "import sys\nfrom reference.newton_common import warm_marker, warm_up\n"
        "warm_marker().touch()\nwarm_up(skip_if_warm=True)\n"
        "assert 'newton' not in sys.modules, 'newton was imported'\n"
        "print(warm_marker())\n"
    )
    env = {**os.environ, "WARP_CACHE_PATH": str(tmp_path / "kernels")}
    done = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        cwd=Path(__file__).parents[2],
        text=True,
        capture_output=True,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    marker = Path(done.stdout.strip())
    assert marker.parent.parent == tmp_path / "kernels"
    assert f"-{importlib.metadata.version('newton')}-" in marker.name
    assert not list(tmp_path.glob("kernels/*/wp_*")), "kernels were compiled or loaded"


def test_twin_off_records_no_floor():
    tr = XPBD.simulate(pendulum(10), 1 / 240, 10, rounding_twin=False)
    assert np.isnan(tr.settings["float32_floor"])


@pytest.mark.parametrize("substeps", [1, 3], ids=["substeps-1", "substeps-3"])
def test_a_captured_graph_replays_the_same_steps(substeps):
    # the hanging rope has drag (the force kernel reads each substep's velocity), two
    # pins and an odd substep count swaps the states' roles each step: two graphs
    model = make_scenario("hanging-rope").model
    runs = [
        XPBD.simulate(model, 1 / 240, 48, substeps=substeps, graph=g, rounding_twin=False)
        for g in (True, False)
    ]
    np.testing.assert_array_equal(runs[0].positions, runs[1].positions)
    np.testing.assert_array_equal(runs[0].velocities, runs[1].velocities)
    assert runs[0].settings["launches"] == "one Warp graph per step"


def test_a_worker_forked_after_the_preload_loads_no_kernel():
    # the runner preloads each planned engine in its parent (EngineBase.preload) before it
    # forks the workers: Newton's solvers imported and their kernels loaded there, so a
    # worker's first Newton runs load no Warp module (each load: a file read and a dlopen)
    code = (
        "import os, sys\n"
        "from warp._src import context\n"
        "from reference import get_engine\n"
        "from experiments.scenarios import make_scenario\n"
        "for name in ('newton-xpbd', 'newton-vbd'):\n"
        "    get_engine(name).preload()\n"
        "pid = os.fork()\n"
        "if pid == 0:\n"
        "    loaded = []\n"
        "    real = context.Module.load\n"
        "    def load(self, device, block_dim=None, *args, **kwargs):\n"
        "        d = context.runtime.get_device(device)\n"
        "        b = block_dim if block_dim is not None else self.options['block_dim']\n"
        "        if self.execs.get((d.context, b)) is None:\n"
        "            loaded.append(self.name)\n"
        "        return real(self, device, block_dim, *args, **kwargs)\n"
        "    context.Module.load = load\n"
        "    for scenario in ('rope',):\n"
        "        model = make_scenario(scenario, {}).model\n"
        "        for name in ('newton-xpbd', 'newton-vbd'):\n"
        "            get_engine(name).simulate(model, 1 / 240, 2)\n"
        "    print(sorted(set(loaded)))\n"
        "    sys.stdout.flush()\n"
        "    os._exit(0)\n"
        "_, status = os.waitpid(pid, 0)\n"
        "sys.exit(os.waitstatus_to_exitcode(status))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=Path(__file__).parents[2], text=True, capture_output=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]", done.stdout


def test_newtons_objects_are_frozen_out_of_the_collector():
    # the half a million objects of Newton's import live as long as the process: frozen
    # (gc.freeze), no collection scans them again, nor the interpreter's exit
    import gc

    from reference.newton_common import newton_solver

    newton = newton_library()
    newton_solver("SolverXPBD")
    assert gc.get_freeze_count() >= 500_000
    tracked = {id(o) for o in gc.get_objects()}
    assert id(newton.ModelBuilder) not in tracked
    assert id(newton.solvers.SolverXPBD) not in tracked


def test_the_float32_floor_is_a_metric_of_the_run(tmp_path: Path):
    # machine-readable beside the table's note (stranger: compare, check and open_results
    # could not see it): metrics.csv carries the twin's distance the run recorded
    from experiments.runner import run_entries
    from experiments.spec import parse_spec
    from experiments.store import ResultsStore

    data = {
        "grid": [
            {
                "group": "g",
                "scenario": "pendulum",
                "duration": 0.25,
                "runs": [{"engine": "newton-xpbd"}, {"engine": "verlet", "method": "shake"}],
            }
        ]
    }
    run_entries(parse_spec(data, "floor").entries, tmp_path, workers=1, quiet=True)
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    floors = {r["engine"]: float(r["value"]) for r in rows if r["metric"] == "float32_floor"}
    assert set(floors) == {"newton-xpbd"}  # a float64 engine has none
    cell = next(r["cell"] for r in rows if r["engine"] == "newton-xpbd")
    with np.load(ResultsStore(tmp_path).cell_path(cell)) as z:
        recorded = json.loads(str(z["settings_used"]))["float32_floor"]
    assert floors["newton-xpbd"] == recorded > 0
    assert next(r["unit"] for r in rows if r["metric"] == "float32_floor") == "m"
