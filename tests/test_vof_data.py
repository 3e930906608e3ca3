"""The committed VOF reference solutions (postprocess/vof/data/*.csv) are physically sane, and
postprocess/vof/make_case.py writes the cases they came from (without OpenFOAM, which CI does
not have: the case files are read as text). Serial session: make_case.py runs in a subprocess."""
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from isph_mpi.checks.analysis import read_series

pytestmark = pytest.mark.serial

VOF = ROOT / "postprocess" / "vof"
DATA = VOF / "data"
BUCHNER = sorted(DATA.glob("buchner_H*_p02H.csv"))
COLUMN_FRONT = sorted(DATA.glob("column_1x2m_*_front.csv"))
COLUMN_FAST = sorted(DATA.glob("column_1x2m_*_fast_water.csv"))


def _csv(path):
    """(column names, {name: array}) of a data file: '#' lines, a header line, numbers."""
    names, a = read_series(path)
    return names, {n: a[:, k] for k, n in enumerate(names)}


def _comments(path):
    return [ln for ln in path.read_text().splitlines() if ln.startswith("#")]


def _summary(path):
    out = {}
    for ln in path.read_text().splitlines()[1:]:
        if not ln.startswith("#") and not ln.startswith("measure,"):
            name, value = ln.split(",")[:2]
            out[name] = float(value)
    return out


def test_data_are_there_and_say_what_made_them():
    files = sorted(DATA.glob("*.csv"))
    assert BUCHNER and COLUMN_FRONT and COLUMN_FAST, [f.name for f in files]
    for f in files:
        head = "\n".join(_comments(f))
        assert "interFoam" in head and "v1912" in head, f.name
        assert "make_case.py" in head and "analyse.py" in head, f.name
        assert "columns:" in head and "cells of" in head, f.name
    assert sum(f.stat().st_size for f in files) < 600_000


@pytest.mark.parametrize("path", BUCHNER, ids=lambda p: p.stem)
def test_buchner_pressure_at_02H(path):
    _, d = _csv(path)
    T, P = d["T"], d["P_02H"]
    assert np.all(np.diff(T) > 0)
    dry = T < 2.3
    assert np.all(np.abs(P[dry]) < 0.02), "pressure before the water arrives"
    rise = T[np.flatnonzero(P > 0.1)[0]]
    assert 2.3 < rise < 3.0, rise
    plateau = P[(T >= 3.0) & (T <= 5.0)].mean() if T[-1] >= 5 else P[(T >= 3.0) & (T <= T[-1])].mean()
    assert 0.3 < plateau < 1.2, plateau
    assert np.all(P > -0.5) and np.all(P < 5.0)
    # the measures written beside the series agree with the series
    s = _summary(path.with_name(path.name.replace("_p02H", "_summary")))
    assert 2.3 < s["first_above_0.35"] < 3.2
    assert 0.3 < s["first_max_box0.01"] < 1.5
    assert 2.2 < s["water_at_wall_T"] < s["first_above_0.35"]
    if T[-1] >= 5:
        assert abs(s["mean_3_5"] - plateau) < 0.05
    if T[-1] >= 7:
        # the second peak is the series' largest P over 5 <= T <= 7 at every step: no bin's mean above it
        assert 5.0 <= s["second_peak_T"] <= 7.0
        assert P[(T >= 5.0) & (T <= 7.0)].max() <= s["second_peak"] + 1e-4
        assert 0.3 < s["second_peak"] < 5.0


def test_buchner_H120_against_H60():
    """Both resolutions run to T = 8 (H/120 continued from 0.75 s); the mean over 3 <= T <= 5
    converges (H/120 0.78 against H/60 0.73, +7.6 %). The second peak does not (a 4 ms impact
    pulse at H/120, 1.59 at T = 6.10, against 0.63 at T = 6.17), so it is not compared."""
    s60, s120 = (_summary(DATA / f"buchner_H{n}_summary.csv") for n in (60, 120))
    for s in (s60, s120):
        assert s["end_T"] >= 7.99 and np.isfinite(s["mean_3_5"]) and np.isfinite(s["second_peak"])
    assert abs(s120["mean_3_5"] / s60["mean_3_5"] - 1.0) < 0.10
    assert abs(s120["first_above_0.35"] - s60["first_above_0.35"]) < 0.05


@pytest.mark.parametrize("path", BUCHNER, ids=lambda p: p.stem)
def test_buchner_momentum_closes_on_the_wall_forces(path):
    """The water's momentum at interFoam's written times against its walls' pressure forces:
    before the surge reaches the far wall (t <= 0.5 s) the x-momentum is the left wall's impulse
    (the column at rest starts from rho g H^2 / 2); over 0.5-0.75 s the far wall's impulse (its
    force series, integrated) is the left wall's less the change of Mx, within 3 %. The
    reference docs/notes/wall_pressure_measurement.md holds isph_mpi's runs against."""
    rho_g, H = 1000.0 * 9.81, 0.6
    _, m = _csv(path.with_name(path.name.replace("_p02H", "_momentum")))
    _, f = _csv(path.with_name(path.name.replace("_p02H", "_wall_force")))
    t, Mx, FL, FF = m["t"], m["Mx"], m["F_left"], m["F_far"]
    assert t[0] == pytest.approx(0.25) and t[1] == pytest.approx(0.5) and t[2] == pytest.approx(0.75)
    assert np.all(np.abs(FF[:2]) < 0.01 * rho_g * H * H / 2), "force on the far wall before the surge"
    left = np.trapezoid(np.r_[rho_g * H * H / 2, FL[:2]], np.r_[0.0, t[:2]])
    assert Mx[1] == pytest.approx(left, rel=0.03)
    tf = f["T"] / np.sqrt(9.81 / H)
    w = (tf >= 0.5) & (tf <= 0.75)
    far = np.trapezoid(f["F_far"][w] * rho_g * H * H, tf[w])
    assert far == pytest.approx(np.trapezoid(FL[1:3], t[1:3]) - (Mx[2] - Mx[1]), rel=0.03)


def test_buchner_momentum_H120_against_H60():
    """The water's x-momentum is converged at H/60: within 1 % of H/120's up to 1.25 s."""
    (_, a), (_, b) = (_csv(DATA / f"buchner_H{n}_momentum.csv") for n in (60, 120))
    for k in range(5):
        assert a["t"][k] == b["t"][k]
        assert a["Mx"][k] == pytest.approx(b["Mx"][k], rel=0.01)


@pytest.mark.parametrize("path", BUCHNER, ids=lambda p: p.stem)
def test_buchner_profiles(path):
    _, d = _csv(path.with_name(path.name.replace("_p02H", "_profiles")))
    y = d["y_over_H"]
    assert np.all(np.diff(y) > 0) and y[-1] <= 1.5
    # at T = 2.6 the water has reached the wall only near the floor
    assert d["P_T2.6"][0] > 0.05 and np.all(np.abs(d["P_T2.6"][y > 0.6]) < 0.05)
    if "P_T3.5" in d:
        assert 0.3 < d["P_T3.5"][y < 0.25].mean() < 2.0


@pytest.mark.parametrize("path", COLUMN_FRONT, ids=lambda p: p.stem)
def test_column_front(path):
    _, d = _csv(path)
    t, x = d["t_s"], d["front_m"]
    assert x[0] == pytest.approx(1.0, abs=0.02)
    assert np.all(np.diff(x) > -0.02), "the front does not go back"
    assert 1.55 < np.interp(0.25, t, x) < 1.70
    assert 0.55 < t[-1] < 0.75 and x[-1] > 3.9, "the surge reaches the far wall at about 0.65 s"


@pytest.mark.parametrize("path", COLUMN_FAST, ids=lambda p: p.stem)
def test_column_fast_water(path):
    _, d = _csv(path)
    t, area = d["t_s"], d["fast_area_m2"]
    assert np.all(area >= 0)
    assert t[0] == pytest.approx(0.70)
    assert 0.75 <= t[np.argmax(area)] <= 0.85, "the fast water is largest near 0.8 s"
    assert 0.005 < area.max() < 0.2
    fast = d["fast_cells"] > 0
    assert np.all(d["max_fast_speed_m_s"][fast] > 8.85) and np.all(d["max_speed_m_s"] < 30)
    assert np.all(d["max_speed_m_s"][fast] == d["max_fast_speed_m_s"][fast])


def _make(tmp_path, *args):
    out = tmp_path / "case"
    r = subprocess.run([sys.executable, str(VOF / "make_case.py"), args[0], str(out), *args[1:]],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return out


def _cells(case):
    m = re.search(r"hex \(0 1 2 3 4 5 6 7\) \((\d+) (\d+) (\d+)\)", (case / "system/blockMeshDict").read_text())
    return tuple(int(v) for v in m.groups())


def _vertices(case):
    text = (case / "system/blockMeshDict").read_text()
    body = text[text.index("vertices"):text.index("blocks")]
    return np.array([[float(v) for v in p.split()] for p in re.findall(r"\(([-\d.e ]+)\)", body)])


@pytest.mark.parametrize("N", [30, 60, 120])
def test_make_case_buchner_cells(tmp_path, N):
    case = _make(tmp_path, "buchner", "--cells-per-H", str(N))
    nx, ny, nz = _cells(case)
    H, L = 0.6, 3.2196  # runs/dambreak_buchner.toml
    assert (nx, ny, nz) == (round(L / (H / N)), round(1.5 * N), 1)
    v = _vertices(case)
    assert v[:, 0].max() == pytest.approx(L) and v[:, 1].max() == pytest.approx(1.5 * H)
    assert abs(L / nx - H / N) < 1e-3 * H / N
    control = (case / "system/controlDict").read_text()
    probes = re.findall(r"\(([-\d.e]+) ([-\d.e]+) ([-\d.e]+)\)", control[control.index("probeLocations"):])
    assert len(probes) == ny
    x = np.array([float(p[0]) for p in probes])
    assert np.allclose(x, L - 0.5 * L / nx), "a half cell off the far wall"
    assert re.search(r"fields\s+\(p alpha.water\)", control), "the static pressure p, not p_rgh"
    assert "writeFormat     ascii" in control and "writeCompression off" in control
    assert "box (-1 -1 -1) (1.2 0.6 1)" in (case / "system/setFieldsDict").read_text()
    for f in ("system/fvSchemes", "system/fvSolution", "constant/transportProperties", "constant/g",
              "constant/turbulenceProperties", "0/alpha.water", "0/U", "0/p_rgh"):
        assert (case / f).is_file(), f
    assert "laminar" in (case / "constant/turbulenceProperties").read_text()


def test_make_case_column_cells(tmp_path):
    case = _make(tmp_path, "column_1x2m", "--cell-m", "0.02", "--end-s", "0.8")
    assert _cells(case) == (200, 250, 1)
    assert re.search(r"endTime\s+0.8;", (case / "system/controlDict").read_text())
    assert "box (-1 -1 -1) (1 2 1)" in (case / "system/setFieldsDict").read_text()
    case2 = _make(tmp_path / "b", "column_1x2m", "--cells-per-H", "200")  # H = 2 m: 1 cm
    assert _cells(case2) == (400, 500, 1)


def test_make_case_help():
    r = subprocess.run([sys.executable, str(VOF / "make_case.py"), "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "--cells-per-H" in r.stdout and "--cell-m" in r.stdout
