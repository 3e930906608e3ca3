"""Write an interFoam (OpenFOAM v1912) case of a 2-D dam break: the VOF reference solutions.

    python postprocess/vof/make_case.py buchner CASE_DIR --cells-per-H 60
    python postprocess/vof/make_case.py column_1x2m CASE_DIR --cell-m 0.02

Two cases, their geometry taken from the isph_mpi case files:

* ``buchner`` (runs/dambreak_buchner.toml): a column 2H long and H = 0.6 m high against the
  left wall of a tank 5.366 H long; the VOF tank is 1.5 H tall, open at the top. The far-wall
  pressure is probed a half cell off the wall at every cell centre of the wall's column of cells
  (p, the static pressure, not p_rgh; and alpha.water), every time step.
* ``column_1x2m`` (runs/dambreak_1x2m.toml): a 1 m x 2 m column (H = 2 m) in a box 4 m wide and
  5 m tall, open at the top. alpha.water is probed along the floor's row of cells every time
  step (the front) and the fields are written every 0.05 s (the fast water).

Both: water 1000 kg/m^3, nu 1e-6 m^2/s; air 1 kg/m^3, nu 1.48e-5 m^2/s; surface tension
0.07 N/m; laminar; no-slip walls; released at once (no gate); the damBreak tutorial's schemes
and solver settings; maxCo = maxAlphaCo = 0.5; uniform square cells (the count along each side
is the side over the requested cell size, rounded). hRef is the top of the box, so p is 0 there.
The case also gets ``case.json`` (geometry and cell counts, read by analyse.py).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: case -> (isph_mpi case file, VOF box height over H, fields' write interval s, end time s)
CASES = {
    "buchner": ("runs/dambreak_buchner.toml", 1.5, 0.25, 1.98),
    "column_1x2m": ("runs/dambreak_1x2m.toml", 2.5, 0.05, 1.1),
}
WATER = {"rho": 1000.0, "nu": 1e-6}
AIR = {"rho": 1.0, "nu": 1.48e-5}
SIGMA = 0.07

HEADER = """/*--------------------------------*- C++ -*----------------------------------*\\
  written by postprocess/vof/make_case.py (isph_mpi) for OpenFOAM v1912
\\*---------------------------------------------------------------------------*/
FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    location    "{loc}";
    object      {obj};
}}
// * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * * //

"""


def geometry(case, cell_m=None, cells_per_H=None):
    """The case's geometry from its isph_mpi case file and the cell counts (dict, SI units)."""
    toml_path, box_over_H, write_s, end_s = CASES[case]
    spec = tomllib.loads((ROOT / toml_path).read_text())
    wall = spec["walls"][0]["points_m"]
    xs = [p[0] for p in wall]
    L = max(xs) - min(xs)
    water = spec["water"][0]["box_m"]
    H = water[3] - water[2]
    if (cell_m is None) == (cells_per_H is None):
        raise ValueError("give the cell size as exactly one of cell_m and cells_per_H")
    ds = cell_m if cell_m is not None else H / cells_per_H
    top = box_over_H * H
    nx, ny = round(L / ds), round(top / ds)
    g = spec["fluid"]["gravity_m_s2"]
    geo = {
        "case": case, "case_file": toml_path, "H_m": H, "length_m": L, "height_m": top,
        "column_m": [water[1] - water[0], H], "nx": nx, "ny": ny, "dx_m": L / nx, "dy_m": top / ny,
        "cell_m_requested": ds, "cells_per_H": H / ds, "g_m_s2": abs(g[1]),
        "rho_water": WATER["rho"], "nu_water": WATER["nu"], "rho_air": AIR["rho"], "nu_air": AIR["nu"],
        "sigma_N_m": SIGMA, "write_interval_s": write_s, "end_s": end_s,
    }
    if case == "buchner":
        probes = spec["probes"]["points_m"]
        geo["probe_heights_m"] = {name: xy[1] for name, xy in probes.items()}
    return geo


def foam(path, cls, obj, body):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(HEADER.format(cls=cls, loc=path.parent.name, obj=obj) + body)


#: the block's faces (vertex numbers of blockMeshDict's one hex): name, patch type, faces
PATCHES = (("leftWall", "wall", "(0 4 7 3)"), ("rightWall", "wall", "(2 6 5 1)"), ("lowerWall", "wall", "(1 5 4 0)"),
           ("atmosphere", "patch", "(3 7 6 2)"), ("frontAndBack", "empty", "(0 3 2 1) (4 5 6 7)"))


def boundary_patches():
    """blockMeshDict's boundary entries: the tank's three walls, the open top, the 2-D faces."""
    return "\n".join(f"    {name}\n    {{\n        type {kind};\n        faces ({faces});\n    }}"
                     for name, kind, faces in PATCHES)


def points_list(pts):
    return "\n".join(f"            ({x:.9g} {y:.9g} {z:.9g})" for x, y, z in pts)


def write_case(geo, out: Path, end_s=None, max_co=0.5):
    out = Path(out)
    L, Ht, nx, ny = geo["length_m"], geo["height_m"], geo["nx"], geo["ny"]
    dx, dy = geo["dx_m"], geo["dy_m"]
    dz = dx
    end_s = geo["end_s"] if end_s is None else end_s
    geo = dict(geo, end_s=end_s, max_co=max_co, dz_m=dz)

    foam(out / "system/blockMeshDict", "dictionary", "blockMeshDict", f"""scale   1;

vertices
(
    (0 0 0)
    ({L:.9g} 0 0)
    ({L:.9g} {Ht:.9g} 0)
    (0 {Ht:.9g} 0)
    (0 0 {dz:.9g})
    ({L:.9g} 0 {dz:.9g})
    ({L:.9g} {Ht:.9g} {dz:.9g})
    (0 {Ht:.9g} {dz:.9g})
);

blocks
(
    hex (0 1 2 3 4 5 6 7) ({nx} {ny} 1) simpleGrading (1 1 1)
);

edges
(
);

boundary
(
{boundary_patches()}
);

mergePatchPairs
(
);
""")

    # probes: cell centres, so the probe reads the cell's own value
    zc = 0.5 * dz
    if geo["case"] == "buchner":
        xw = L - 0.5 * dx
        pts = [(xw, (j + 0.5) * dy, zc) for j in range(ny)]
        probe = f"""    wallProbes
    {{
        type            probes;
        libs            ("libsampling.so");
        writeControl    timeStep;
        writeInterval   1;
        fields          (p alpha.water);
        probeLocations
        (
{points_list(pts)}
        );
    }}
"""
    else:
        pts = [((i + 0.5) * dx, 0.5 * dy, zc) for i in range(nx)]
        probe = f"""    floorProbes
    {{
        type            probes;
        libs            ("libsampling.so");
        writeControl    timeStep;
        writeInterval   1;
        fields          (alpha.water);
        probeLocations
        (
{points_list(pts)}
        );
    }}
"""
    foam(out / "system/controlDict", "dictionary", "controlDict", f"""application     interFoam;

startFrom       startTime;
startTime       0;
stopAt          endTime;
endTime         {end_s:.9g};
deltaT          1e-4;

writeControl    adjustable;
writeInterval   {geo["write_interval_s"]:.9g};
purgeWrite      0;
writeFormat     ascii;
writePrecision  8;
writeCompression off;
timeFormat      general;
timePrecision   8;
runTimeModifiable yes;

adjustTimeStep  yes;
maxCo           {max_co:.9g};
maxAlphaCo      {max_co:.9g};
maxDeltaT       1;

functions
{{
{probe}}}
""")

    foam(out / "system/fvSchemes", "dictionary", "fvSchemes", """ddtSchemes
{
    default         Euler;
}

gradSchemes
{
    default         Gauss linear;
}

divSchemes
{
    div(rhoPhi,U)   Gauss linearUpwind grad(U);
    div(phi,alpha)  Gauss vanLeer;
    div(phirb,alpha) Gauss linear;
    div(((rho*nuEff)*dev2(T(grad(U))))) Gauss linear;
}

laplacianSchemes
{
    default         Gauss linear corrected;
}

interpolationSchemes
{
    default         linear;
}

snGradSchemes
{
    default         corrected;
}
""")

    foam(out / "system/fvSolution", "dictionary", "fvSolution", """solvers
{
    "alpha.water.*"
    {
        nAlphaCorr      2;
        nAlphaSubCycles 1;
        cAlpha          1;

        MULESCorr       yes;
        nLimiterIter    3;

        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-8;
        relTol          0;
    }

    "pcorr.*"
    {
        solver          PCG;
        preconditioner  DIC;
        tolerance       1e-5;
        relTol          0;
    }

    p_rgh
    {
        solver          PCG;
        preconditioner  DIC;
        tolerance       1e-07;
        relTol          0.05;
    }

    p_rghFinal
    {
        $p_rgh;
        relTol          0;
    }

    U
    {
        solver          smoothSolver;
        smoother        symGaussSeidel;
        tolerance       1e-06;
        relTol          0;
    }
}

PIMPLE
{
    momentumPredictor no;
    nOuterCorrectors 1;
    nCorrectors     3;
    nNonOrthogonalCorrectors 0;
}

relaxationFactors
{
    equations
    {
        ".*" 1;
    }
}
""")

    cw, ch = geo["column_m"]
    foam(out / "system/setFieldsDict", "dictionary", "setFieldsDict", f"""defaultFieldValues
(
    volScalarFieldValue alpha.water 0
);

regions
(
    boxToCell
    {{
        box (-1 -1 -1) ({cw:.9g} {ch:.9g} 1);
        fieldValues
        (
            volScalarFieldValue alpha.water 1
        );
    }}
);
""")

    foam(out / "constant/transportProperties", "dictionary", "transportProperties", f"""phases          (water air);

water
{{
    transportModel  Newtonian;
    nu              {WATER["nu"]:.9g};
    rho             {WATER["rho"]:.9g};
}}

air
{{
    transportModel  Newtonian;
    nu              {AIR["nu"]:.9g};
    rho             {AIR["rho"]:.9g};
}}

sigma           {SIGMA:.9g};
""")
    foam(out / "constant/g", "uniformDimensionedVectorField", "g", f"""dimensions      [0 1 -2 0 0 0 0];
value           (0 {-geo["g_m_s2"]:.9g} 0);
""")
    foam(out / "constant/hRef", "uniformDimensionedScalarField", "hRef", f"""dimensions      [0 1 0 0 0 0 0];
value           {Ht:.9g};
""")
    foam(out / "constant/turbulenceProperties", "dictionary", "turbulenceProperties", """simulationType  laminar;
""")

    walls = "    \"(leftWall|rightWall|lowerWall)\"\n"
    foam(out / "0/alpha.water", "volScalarField", "alpha.water", f"""dimensions      [0 0 0 0 0 0 0];

internalField   uniform 0;

boundaryField
{{
{walls}    {{
        type            zeroGradient;
    }}
    atmosphere
    {{
        type            inletOutlet;
        inletValue      uniform 0;
        value           uniform 0;
    }}
    frontAndBack
    {{
        type            empty;
    }}
}}
""")
    foam(out / "0/U", "volVectorField", "U", f"""dimensions      [0 1 -1 0 0 0 0];

internalField   uniform (0 0 0);

boundaryField
{{
{walls}    {{
        type            noSlip;
    }}
    atmosphere
    {{
        type            pressureInletOutletVelocity;
        value           uniform (0 0 0);
    }}
    frontAndBack
    {{
        type            empty;
    }}
}}
""")
    foam(out / "0/p_rgh", "volScalarField", "p_rgh", f"""dimensions      [1 -1 -2 0 0 0 0];

internalField   uniform 0;

boundaryField
{{
{walls}    {{
        type            fixedFluxPressure;
        value           uniform 0;
    }}
    atmosphere
    {{
        type            totalPressure;
        p0              uniform 0;
    }}
    frontAndBack
    {{
        type            empty;
    }}
}}
""")
    (out / "case.json").write_text(json.dumps(geo, indent=1) + "\n")
    return geo


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("case", choices=sorted(CASES), help="which dam break: buchner (H = 0.6 m, the "
                    "far-wall pressure) or column_1x2m (1 m x 2 m column, H = 2 m, the front and the jet)")
    ap.add_argument("out", type=Path, help="the case folder to write (made if missing; its files are overwritten)")
    size = ap.add_mutually_exclusive_group(required=True)
    size.add_argument("--cells-per-H", type=float, metavar="N", help="cell size H/N (H = the water column's height)")
    size.add_argument("--cell-m", type=float, metavar="DS", help="cell size in metres")
    ap.add_argument("--end-s", type=float, default=None, help="end time in s (default: the case's, "
                    "buchner 1.98 s = T 8, column_1x2m 1.1 s)")
    ap.add_argument("--end-T", type=float, default=None, help="end time as T = t sqrt(g/H) (instead of --end-s)")
    ap.add_argument("--max-co", type=float, default=0.5, help="maxCo and maxAlphaCo (default 0.5)")
    args = ap.parse_args(argv)
    if args.cells_per_H is not None and args.cells_per_H <= 0 or args.cell_m is not None and args.cell_m <= 0:
        ap.error("the cell size must be positive")
    geo = geometry(args.case, cell_m=args.cell_m, cells_per_H=args.cells_per_H)
    end_s = args.end_s
    if args.end_T is not None:
        end_s = args.end_T / math.sqrt(geo["g_m_s2"] / geo["H_m"])
    argv = sys.argv[1:] if argv is None else list(argv)
    geo["command"] = "python postprocess/vof/make_case.py " + " ".join(map(str, argv))
    geo["run_command"] = "postprocess/vof/run.sh " + " ".join(map(str, argv))
    geo = write_case(geo, args.out, end_s=end_s, max_co=args.max_co)
    print(f"{args.out}: {geo['case']}, {geo['nx']} x {geo['ny']} cells of {geo['dx_m']:.5g} x {geo['dy_m']:.5g} m, "
          f"to {geo['end_s']:.4g} s")


if __name__ == "__main__":
    main()
