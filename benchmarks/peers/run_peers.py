"""Side by side: hfao against the horizon tools people use today (issue 6).

    python benchmarks/peers/run_peers.py --out peers-out
        [--dems minnesota slovenia swiss] [--directions 16 32] [--radii 10 100 1000]
        [--tools hfao rvt saga grass whitebox xrspatial] [--unlimited]

Runs hfao (CPU backend) and every installed peer on the same DEM, directions and
search radius, times each (best of a few runs), and compares every output with
hfao's and with hfao's brute-force reference (float64 ray march over the bilinear
surface, ``backend="reference"``), both computed for the same definition and the
same boundary. Peers that are not installed are listed and skipped; a run whose
time, estimated from the tool's earlier runs, would exceed --limit seconds is
skipped and its estimate printed instead. Writes results.md, results.json,
time_vs_radius.png and svf_side_by_side.png (the case of --image: by default the
Swiss DEM at D = 16, R = 100 where that is run, else the first case) into --out.

Every quantity is compared as a function of the horizon elevations g_k at the D
azimuths 2*pi*k/D (clockwise from north), computed from hfao's and the reference's
horizon angles with the formula the peer uses (`DERIVED`).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
if not DATA.is_dir():  # a checkout beside shared/, or HFAO_DATA
    DATA = Path(os.environ.get("HFAO_DATA", "/work/shared/data"))


# --- DEMs ------------------------------------------------------------------


def _read_tif(name: str):
    import rasterio

    with rasterio.open(DATA / name) as ds:
        return ds.read(1).astype(np.float32), float(ds.res[0])


def _minnesota():
    return _read_tif("small_lidar_minnesota_1m_400px.tif")


def _slovenia():
    return _read_tif("medium_lidar_slovenia_TM1_564_146.tif")


def _slovenia1024():
    # Mirrored copies beside the tile: 1024² without cliffs at the seams.
    z, cell = _slovenia()
    z = np.block([[z, z[:, ::-1]], [z[::-1], z[::-1, ::-1]]])
    return np.ascontiguousarray(z[:1024, :1024]), cell


def _swiss():
    from PIL import Image

    # Unitless 16-bit heightmap; the data README suggests 10 m cells, 65535 = 3000 m.
    h = np.array(Image.open(DATA / "heightmap16_swisstopo_bevy_terrain_1024.png"))
    return (h.astype(np.float32) * (3000.0 / 65535.0)), 10.0


DEMS = {
    "minnesota": (_minnesota, "Minnesota LiDAR 400², 1 m"),
    "slovenia": (_slovenia, "Slovenia LiDAR 1000², 1 m"),
    "slovenia1024": (_slovenia1024, "Slovenia LiDAR mirrored to 1024², 1 m"),
    "swiss": (_swiss, "swisstopo heightmap 1024², 10 m cells, 0-3000 m"),
}


# --- quantities from horizon angles -----------------------------------------


def _gradient(z: np.ndarray, cell: float):
    """Slope (rad) and downslope azimuth (rad, clockwise from north) from central
    differences (one-sided at the edges), as SAGA's Get_Gradient."""
    dz_drow, dz_dcol = np.gradient(z.astype(np.float64), cell)
    east, north = dz_dcol, -dz_drow  # row 0 is north
    slope = np.arctan(np.hypot(east, north))
    aspect = np.arctan2(-east, -north)  # the direction the surface falls towards
    return slope, aspect


def _svf(g, z, cell):
    return 1.0 - np.sin(np.maximum(g, 0.0)).mean(axis=0)


def _openness(g, z, cell):
    return (np.pi / 2 - g).mean(axis=0)


def _visible_sky(g, z, cell):
    return (np.pi / 2 - np.maximum(g, 0.0)).mean(axis=0)


def _svf_boehner(g, z, cell):
    # Böhner & Antonić 2009 / Häntzschel et al. 2005 (SAGA's "Sky View Factor"):
    # mean of cos(b) cos²(p) + sin(b) cos(az - aspect) (pi/2 - p - sin p cos p),
    # p = max(horizon, 0), b the slope.
    slope, aspect = _gradient(z, cell)
    azimuths = 2 * np.pi * np.arange(g.shape[0]) / g.shape[0]
    p = np.maximum(g.astype(np.float64), 0.0)
    c = np.cos(azimuths[:, None, None] - aspect[None])
    terms = np.cos(slope) * np.cos(p) ** 2 + np.sin(slope) * c * (
        np.pi / 2 - p - np.sin(p) * np.cos(p)
    )
    return terms.mean(axis=0)


DERIVED = {
    "svf": (_svf, "1 - mean sin(max(g, 0)) (Zakšek et al. 2011)"),
    "openness": (_openness, "mean(pi/2 - g), rad (Yokoyama et al. 2002)"),
    "visible_sky": (_visible_sky, "mean(pi/2 - max(g, 0)), rad (SAGA 'Visible Sky' x pi/200)"),
    "svf_boehner": (_svf_boehner, "slope-weighted SVF (Böhner & Antonić 2009), SAGA's 'SVF'"),
}


# --- peers: one adapter each ------------------------------------------------


def _version(dist: str):
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _write_tif(path: Path, z: np.ndarray, cell: float, crs=None) -> None:
    import rasterio
    from rasterio.transform import from_origin

    rows, cols = z.shape
    profile = dict(driver="GTiff", width=cols, height=rows, count=1, dtype="float32", crs=crs)
    west = 0.0 if crs is None else 500000.0 - cols * cell / 2  # centred on the meridian
    transform = from_origin(west, rows * cell, cell, cell)
    with rasterio.open(path, "w", transform=transform, **profile) as ds:
        ds.write(z.astype(np.float32), 1)


def _read_grid(path: Path) -> np.ndarray:
    import rasterio

    with rasterio.open(path) as ds:
        a = ds.read(1, masked=True)
    return np.ma.filled(a.astype(np.float64), np.nan)


@dataclass
class Peer:
    """A tool: `run(z, cell, directions, radius_cells, tmp)` -> ({quantity: array},
    seconds) with the time the tool itself took; `version()` is None when absent."""

    run: object
    version: object
    boundary: str = "open"  # what the tool assumes beyond the edges
    padded: bool = False  # its cost grows with the padded field (RVT)
    threads: str = "2"
    notes: dict = field(default_factory=dict)  # quantity -> how it differs


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def _run_hfao(boundary):
    def run(z, cell, directions, radius, tmp):
        import hfao

        reach = None if radius is None else radius * cell
        out, secs = _timed(
            lambda: hfao.compute(
                z,
                ("svf", "openness"),
                cell_size=cell,
                directions=directions,
                max_distance=reach,
                boundary=boundary,
                backend="cpu",
            )
        )
        return out, secs

    return run


def _hfao_version():
    import hfao

    return hfao.__version__


def _run_rvt(z, cell, directions, radius, tmp):
    import rvt.vis

    out, secs = _timed(
        lambda: rvt.vis.sky_view_factor(
            z,
            resolution=cell,
            compute_svf=True,
            compute_opns=True,
            svf_n_dir=directions,
            svf_r_max=radius,
            svf_noise=0,
        )
    )
    return {"svf": out["svf"], "openness": np.radians(out["opns"])}, secs


_SAGA_STARTUP = {}


def _saga(args: list, tmp: Path) -> float:
    """Seconds of one saga_cmd call less the program's own start-up (loading its
    tool libraries, ~1.5 s here, measured once on an 8 x 8 grid)."""
    if "s" not in _SAGA_STARTUP:
        tiny = tmp / "tiny.tif"
        _write_tif(tiny, np.zeros((8, 8), np.float32), 1.0)
        cmd = ["saga_cmd", "-f=q", "ta_lighting", "3", f"-DEM={tiny}"]
        cmd += [f"-VISIBLE={tmp / 'tv.sdat'}", f"-SVF={tmp / 'ts.sdat'}", "-RADIUS=1"]
        _SAGA_STARTUP["s"] = min(_timed(lambda: _check(cmd))[1] for _ in range(3))
    _, secs = _timed(lambda: _check(["saga_cmd", "-f=q", *args]))
    return max(secs - _SAGA_STARTUP["s"], 0.0)


def _check(cmd, **kw):
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw)


def _run_saga(z, cell, directions, radius, tmp):
    dem = tmp / "dem.tif"
    _write_tif(dem, z, cell)
    reach = f"-RADIUS={radius * cell}"
    t_svf = _saga(
        ["ta_lighting", "3", f"-DEM={dem}", f"-VISIBLE={tmp / 'vis.sdat'}"]
        + [f"-SVF={tmp / 'svf.sdat'}", reach, f"-NDIRS={directions}", "-METHOD=0"],
        tmp,
    )
    t_open = _saga(
        ["ta_lighting", "5", f"-DEM={dem}", f"-POS={tmp / 'pos.sdat'}", reach]
        + [f"-NDIRS={directions}", "-METHOD=1", "-UNIT=0", "-NADIR=1", "-DIRECTIONS=1"],
        tmp,
    )
    out = {
        "svf_boehner": _read_grid(tmp / "svf.sdat"),
        "visible_sky": _read_grid(tmp / "vis.sdat") * (np.pi / 200.0),  # percent -> rad
        "openness": _read_grid(tmp / "pos.sdat"),
    }
    return out, {"svf_boehner": t_svf, "visible_sky": t_svf, "openness": t_open}


def _saga_version():
    if not shutil.which("saga_cmd"):
        return None
    text = subprocess.run(["saga_cmd", "--version"], capture_output=True, text=True).stdout
    return next((w for w in text.split() if w[:1].isdigit()), "?")


_GRASS_SCRIPT = """set -e
r.in.gdal --quiet input={dem} output=dem
g.region raster=dem
t0=$(date +%s.%N)
r.horizon --quiet elevation=dem step={step} start=0 end=360 {reach} output=hor
t1=$(date +%s.%N)
echo "$t0 $t1" > {tmp}/grass_time
for m in $(g.list type=raster pattern='hor_*'); do
  r.out.gdal --quiet -f input=$m output={tmp}/$m.tif format=GTiff type=Float32
done
"""


def _run_grass(z, cell, directions, radius, tmp):
    # r.horizon needs a projected location. UTM 33N with the grid on the equator and
    # centred on the central meridian: grid north is true north there (no convergence).
    dem = tmp / "dem.tif"
    _write_tif(dem, z, cell, crs="EPSG:32633")
    reach = f"maxdistance={radius * cell}" if radius is not None else ""
    script = tmp / "grass.sh"
    step = 360.0 / directions
    script.write_text(_GRASS_SCRIPT.format(dem=dem, step=f"{step:g}", reach=reach, tmp=tmp))
    _check(["grass", "--tmp-location", "EPSG:32633", "--exec", "bash", str(script)])
    t0, t1 = map(float, (tmp / "grass_time").read_text().split())
    g = np.empty((directions,) + z.shape)
    files = sorted(tmp.glob("hor_*.tif"))
    if len(files) != directions:
        raise RuntimeError(f"r.horizon wrote {len(files)} maps for {directions} directions")
    for f in files:
        ccw_from_east = float(f.stem[4:].replace("_", "."))
        # GRASS: counter-clockwise from east; hfao: clockwise from north.
        k = round(((90.0 - ccw_from_east) % 360.0) / step) % directions
        g[k] = _read_grid(f)
    return {q: DERIVED[q][0](g, z, cell) for q in ("svf", "openness")}, t1 - t0


def _grass_version():
    if not shutil.which("grass"):
        return None
    done = subprocess.run(["grass", "--version"], capture_output=True, text=True)
    words = (done.stdout + done.stderr).split()
    return words[2] if words[:2] == ["GRASS", "GIS"] else "?"


def _run_whitebox(z, cell, directions, radius, tmp):
    import whitebox_workflows as wbw

    wbe = wbw.WbEnvironment()
    wbe.verbose = False
    dem = tmp / "dem.tif"
    _write_tif(dem, z, cell)
    raster = wbe.read_raster(str(dem))
    svf, secs = _timed(
        lambda: wbe.sky_view_factor(
            raster,
            az_fraction=360.0 / directions,
            max_dist=radius * cell,
            observer_hgt_offset=0.0,
        )
    )
    return {"svf": np.asarray(svf.to_numpy(), dtype=np.float64)}, secs


def _run_xrspatial(z, cell, directions, radius, tmp):
    import xarray as xr
    from xrspatial import sky_view_factor

    rows, cols = z.shape
    coords = {"y": (rows - 0.5 - np.arange(rows)) * cell, "x": (np.arange(cols) + 0.5) * cell}
    agg = xr.DataArray(z, dims=("y", "x"), coords=coords)
    # Numba compiles on the first call: not part of the time.
    sky_view_factor(agg[:8, :8], max_radius=2, n_directions=4, cellsize_x=cell, cellsize_y=cell)
    out, secs = _timed(
        lambda: sky_view_factor(
            agg, max_radius=radius, n_directions=directions, cellsize_x=cell, cellsize_y=cell
        )
    )
    return {"svf": out.values}, secs


PEERS = {
    "hfao": Peer(_run_hfao("open"), _hfao_version),
    "hfao-reflect": Peer(_run_hfao("reflect"), _hfao_version, boundary="reflect"),
    "rvt": Peer(
        _run_rvt,
        lambda: _version("rvt-py"),
        boundary="reflect",
        padded=True,
        threads="1 (numpy)",
        notes={
            "svf": "ray samples rounded to cells (nearest), reflect-padded",
            "openness": "as svf; degrees converted to rad",
        },
    ),
    "saga": Peer(
        _run_saga,
        _saga_version,
        notes={
            "svf_boehner": "SAGA 'Sky View Factor' is slope-weighted (Böhner), not Zakšek's; "
            "nearest cell, unit steps",
            "visible_sky": "SAGA 'Visible Sky' (%): openness with horizons clipped at 0",
            "openness": "ta_lighting 5, line tracing, nearest cell",
        },
    ),
    "grass": Peer(
        _run_grass,
        _grass_version,
        threads="1",
        notes={
            "svf": "from r.horizon (CCW from east, converted); nearest cell; Earth curvature",
            "openness": "as svf",
        },
    ),
    "whitebox": Peer(
        _run_whitebox,
        lambda: _version("whitebox-workflows"),
        notes={"svf": "observer_hgt_offset 0; openness not compared (8 directions only)"},
    ),
    "xrspatial": Peer(
        _run_xrspatial,
        lambda: _version("xarray-spatial"),
        threads="1 (numba)",
        notes={"svf": "samples rounded to cells, unit steps"},
    ),
}
#: Tools that can't be run here, and why (reported in every table).
NOT_RUN = {
    "whitebox (plain)": "downloads its binary at first use; no network here",
    "grass r.skyview": "an addon (g.extension fetches it from the network); "
    "SVF and openness are derived from r.horizon instead",
}


# --- reference, comparison, timing ------------------------------------------


def reference_horizons(z, cell, directions, radius, boundary, backend):
    import hfao

    reach = None if radius is None else radius * cell
    t = time.perf_counter()
    g = hfao.compute(
        z,
        ("horizon",),
        cell_size=cell,
        directions=directions,
        max_distance=reach,
        boundary=boundary,
        backend=backend,
    )["horizon"]
    return g.astype(np.float64), time.perf_counter() - t


def interior(shape, radius):
    """Cells at least min(radius, n/8) from every edge (all radii: see README)."""
    n = min(shape)
    border = n // 8 if radius is None else min(radius, n // 8)
    mask = np.zeros(shape, bool)
    mask[border : shape[0] - border, border : shape[1] - border] = True
    return mask, border


def difference(a, b, mask):
    d = np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))[mask]
    d = d[np.isfinite(d)]
    if d.size == 0:
        return None
    return {"mean": float(d.mean()), "p99": float(np.percentile(d, 99)), "max": float(d.max())}


def work(peer: Peer, shape, directions, radius):
    """Cost model for skipping: texels x directions x steps along a ray."""
    rows, cols = shape
    steps = math.hypot(rows, cols) if radius is None else min(radius, math.hypot(rows, cols))
    if peer.padded and radius is not None:
        # The padded field is R wider on each side and its rays always take R steps.
        rows, cols, steps = rows + 2 * radius, cols + 2 * radius, radius
    elif peer.padded:
        # Unlimited with a mirrored boundary: hfao pads one copy of the field each side.
        rows, cols = 3 * rows, 3 * cols
        steps = math.hypot(rows, cols)
    return rows * cols * directions * max(steps, 1.0)


def best_of(peer, z, cell, directions, radius, repeat, tmp):
    """Run `repeat` times (once when a run took over 20 s): outputs, best seconds."""
    best = None
    out = None
    for _ in range(repeat):
        run_dir = Path(tempfile.mkdtemp(dir=tmp))  # a fresh folder: tools refuse to overwrite
        out, secs = peer.run(z, cell, directions, radius, run_dir)
        if not isinstance(secs, dict):
            secs = {q: secs for q in out}
        best = secs if best is None else {q: min(best[q], secs[q]) for q in secs}
        if max(secs.values()) > 20.0:
            break
    return out, best


# --- the matrix ---------------------------------------------------------------


def run_case(dem, z, cell, directions, radius, tools, args, rates, keep):
    """All tools on one DEM / D / radius: rows of the table."""
    rows = []
    tag = f"{dem} D={directions} R={'unlimited' if radius is None else radius}"
    label = "unlimited" if radius is None else radius
    mask, border = interior(z.shape, radius)
    boundaries = {PEERS[t].boundary for t in tools}

    # Reference and hfao horizons per boundary the tools assume.
    horizons = {}
    for boundary in sorted(boundaries):
        g_hfao, _ = reference_horizons(z, cell, directions, radius, boundary, "cpu")
        ref_work = work(Peer(None, None, padded=boundary != "open"), z.shape, directions, radius)
        estimate = rates.get("reference", 0.0) * ref_work
        g_ref, ref_secs = None, None
        if estimate <= args.reference_limit:
            g_ref, ref_secs = reference_horizons(z, cell, directions, radius, boundary, "reference")
            rates["reference"] = ref_secs / ref_work
            print(f"  {tag}: reference ({boundary}) {ref_secs:.1f} s", flush=True)
        else:
            print(f"  {tag}: reference ({boundary}) skipped, est. {estimate:.0f} s", flush=True)
        horizons[boundary] = (g_hfao, g_ref, ref_secs, estimate)

    hfao_time = {}
    with tempfile.TemporaryDirectory(prefix="hfao-peers-") as tmpdir:
        tmp = Path(tmpdir)
        for tool in tools:
            peer = PEERS[tool]
            if radius is None and not tool.startswith("hfao"):
                continue  # peers run at finite radii only
            g_hfao, g_ref, ref_secs, ref_est = horizons[peer.boundary]
            estimate = rates.get(tool, 0.0) * work(peer, z.shape, directions, radius)
            base = dict(
                dem=dem,
                size=f"{z.shape[0]}x{z.shape[1]}",
                cell=cell,
                directions=directions,
                radius=label,
                tool=tool,
                border=border,
                boundary=peer.boundary,
                threads=peer.threads,
            )
            if estimate > args.limit:
                rows.append(
                    dict(
                        base,
                        quantity="*",
                        seconds=None,
                        estimate=estimate,
                        note=f"skipped: est. {estimate:.0f} s > {args.limit:.0f} s",
                    )
                )
                print(f"  {tag}: {tool} skipped (est. {estimate:.0f} s)", flush=True)
                continue
            repeat = args.repeat if tool.startswith("hfao") else args.peer_repeat
            try:
                out, secs = best_of(peer, z, cell, directions, radius, repeat, tmp)
            except Exception as e:  # a peer failing is a result, not a crash
                rows.append(dict(base, quantity="*", seconds=None, note=f"failed: {e}"[:200]))
                print(f"  {tag}: {tool} failed: {e}", flush=True)
                continue
            rates[tool] = max(secs.values()) / work(peer, z.shape, directions, radius)
            if tool.startswith("hfao"):
                hfao_time[peer.boundary] = secs["svf"]
                # hfao's row covers every definition the peers use, from its horizons.
                out = {q: DERIVED[q][0](g_hfao, z, cell) for q in DERIVED}
                secs = {q: secs["svf"] for q in out}
            for q, value in out.items():
                derive = DERIVED[q][0]
                ours = derive(g_hfao, z, cell)
                ref = None if g_ref is None else derive(g_ref, z, cell)
                fast = hfao_time.get(peer.boundary, hfao_time.get("open"))
                rows.append(
                    dict(
                        base,
                        quantity=q,
                        seconds=secs[q],
                        speedup=None if fast is None or tool.startswith("hfao") else secs[q] / fast,
                        vs_hfao=None if tool.startswith("hfao") else difference(value, ours, mask),
                        vs_reference=None if ref is None else difference(value, ref, mask),
                        reference_seconds=ref_secs,
                        note=_join(
                            peer.notes.get(q, ""),
                            ""
                            if g_ref is not None
                            else f"reference skipped (est. {ref_est:.0f} s)",
                        ),
                    )
                )
                if keep is not None and q == "svf":
                    keep.setdefault(tool, value)
            print(
                f"  {tag}: {tool} "
                + ", ".join(f"{q} {s:.3f} s" for q, s in secs.items() if q in out),
                flush=True,
            )
        if keep is not None and horizons["open"][1] is not None:
            keep.setdefault("reference", _svf(horizons["open"][1], z, cell))
    return rows


# --- output -----------------------------------------------------------------


def _join(*parts) -> str:
    return "; ".join(p for p in parts if p)


def _f(x, digits=4):
    return "-" if x is None else f"{x:.{digits}f}"


def _diff(d):
    return "-" if d is None else f"{d['mean']:.4f} / {d['p99']:.4f} / {d['max']:.3f}"


def markdown(rows) -> str:
    head = (
        "| DEM | D | R (cells) | tool | quantity | seconds | tool / hfao | "
        "vs hfao mean / p99 / max | vs reference mean / p99 / max | notes |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        secs = _f(r.get("seconds"), 3)
        ratio = "-" if r.get("speedup") is None else f"{r['speedup']:.3g}×"
        lines.append(
            f"| {r['dem']} | {r['directions']} | {r['radius']} | {r['tool']} | {r['quantity']} | "
            f"{secs} | {ratio} | {_diff(r.get('vs_hfao'))} | {_diff(r.get('vs_reference'))} | "
            f"{r.get('note', '')} |"
        )
    return head + "\n".join(lines) + "\n"


def machine() -> dict:
    cpu = "?"
    try:
        cpu = next(
            line.split(":", 1)[1].strip()
            for line in open("/proc/cpuinfo")
            if line.startswith("model name")
        )
    except (OSError, StopIteration):
        pass
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
        cwd=Path(__file__).parent,
    ).stdout.strip()
    return {
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "commit": commit,
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "python": platform.python_version(),
    }


def plot_times(rows, out: Path, dem: str, directions: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    by_tool = {}
    for r in rows:
        if r["dem"] != dem or r["directions"] != directions or r.get("seconds") is None:
            continue
        if r["quantity"] not in ("svf", "svf_boehner") or r["radius"] == "unlimited":
            continue
        by_tool.setdefault(r["tool"], []).append((r["radius"], r["seconds"]))
    for tool, points in sorted(by_tool.items()):
        points.sort()
        ax.plot(*zip(*points), marker="o", label=tool)
    unlimited = [
        r
        for r in rows
        if r["dem"] == dem
        and r["directions"] == directions
        and r["radius"] == "unlimited"
        and r["tool"] == "hfao"
        and r["quantity"] == "svf"
    ]
    if unlimited:
        ax.axhline(unlimited[0]["seconds"], color="k", ls=":", lw=1, label="hfao, unlimited")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("search radius (cells)")
    ax.set_ylabel("seconds (best of runs)")
    ax.set_title(f"SVF, {DEMS[dem][1]}, D = {directions}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def plot_svf(images: dict, out: Path, title: str, crop: int = 256) -> None:
    """Each tool's SVF (top, one grey scale) and its difference from the
    reference (bottom, one colour scale) on the central crop x crop cells."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = ("reference", "hfao", "rvt", "grass", "whitebox", "xrspatial")
    names = [n for n in order if n in images]
    rows, cols = images[names[0]].shape
    r0, c0 = max((rows - crop) // 2, 0), max((cols - crop) // 2, 0)
    view = {n: np.asarray(images[n], np.float64)[r0 : r0 + crop, c0 : c0 + crop] for n in names}
    truth = view.get("reference", view["hfao"])
    lo, hi = np.nanpercentile(truth, [1, 99])
    fig, axes = plt.subplots(2, len(names), figsize=(2.2 * len(names) + 1.2, 4.8), squeeze=False)
    for k, name in enumerate(names):
        top = axes[0, k].imshow(view[name], cmap="gray", vmin=lo, vmax=hi)
        axes[0, k].set_title(name)
        bottom = axes[1, k].imshow(view[name] - truth, cmap="RdBu", vmin=-0.05, vmax=0.05)
        for ax in axes[:, k]:
            ax.set_axis_off()
    fig.colorbar(top, ax=axes[0].tolist(), shrink=0.8, label="SVF")
    fig.colorbar(bottom, ax=axes[1].tolist(), shrink=0.8, label="minus reference")
    fig.suptitle(f"{title}; central {crop}² cells")
    fig.savefig(out, dpi=80)
    plt.close(fig)


def picture_case(dems, directions, radii, image=None) -> tuple:
    """The case ``(dem, D, R)`` (as strings) whose SVF svf_side_by_side.png shows:
    `image` ("DEM:D:R") where given, else the Swiss DEM at D = 16, R = 100 cells
    where that case is run, else the first case run."""
    if image is not None:
        dem, d, r = image.split(":")
        return dem, d, r
    cases = [(dem, str(d), str(r)) for dem in dems for d in directions for r in radii]
    default = ("swiss", "16", "100")
    return default if default in cases else cases[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--dems", nargs="+", default=["minnesota", "slovenia", "swiss"], choices=list(DEMS)
    )
    ap.add_argument("--directions", type=int, nargs="+", default=[16, 32])
    ap.add_argument("--radii", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--tools", nargs="+", default=list(PEERS), choices=list(PEERS))
    ap.add_argument("--unlimited", action="store_true", help="also hfao at unlimited radius")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--repeat", type=int, default=3, help="runs of hfao (best is kept)")
    ap.add_argument("--peer-repeat", type=int, default=2, help="runs of each peer")
    ap.add_argument("--limit", type=float, default=300.0, help="skip runs estimated slower")
    ap.add_argument("--reference-limit", type=float, default=300.0)
    ap.add_argument(
        "--image",
        default=None,
        help="DEM:D:R of the SVF picture [default: swiss:16:100 if run, else the first case]",
    )
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    tools, absent = [], {}
    for name in args.tools:
        try:
            version = PEERS[name].version()
        except Exception:  # noqa: BLE001 - a broken install counts as absent
            version = None
        if version is None:
            absent[name] = "not installed"
        else:
            tools.append(name)
    if "hfao" not in tools:
        tools.insert(0, "hfao")
    versions = {t: PEERS[t].version() for t in tools}
    print("tools:", ", ".join(f"{t} {versions[t]}" for t in tools))
    for name, why in {**absent, **NOT_RUN}.items():
        print(f"not run: {name}: {why}")

    meta = machine()
    meta.update(
        command=" ".join([Path(sys.executable).name, *sys.argv]),
        versions=versions,
        not_run={**absent, **NOT_RUN},
        definitions={q: text for q, (_, text) in DERIVED.items()},
    )
    header = (
        f"{meta['date']}, commit {meta['commit']}, {meta['nproc']} CPUs ({meta['cpu']}), "
        f"Python {meta['python']}\n\nCommand: `{meta['command']}`\n\nTools: "
        + ", ".join(f"{t} {v}" for t, v in versions.items())
        + "\n\nNot run: "
        + "; ".join(f"{k}: {v}" for k, v in meta["not_run"].items())
        + "\n\n"
    )

    def write(rows):  # after every case, so a run stopped part-way keeps its tables
        (args.out / "results.md").write_text(header + markdown(rows))
        (args.out / "results.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))

    radii = sorted(args.radii) + ([None] if args.unlimited else [])
    image_dem, image_d, image_r = picture_case(args.dems, args.directions, radii, args.image)
    rates, rows, images = {}, [], {}
    for dem in args.dems:
        z, cell = DEMS[dem][0]()
        print(f"{dem}: {z.shape[0]}x{z.shape[1]}, cell {cell} m", flush=True)
        for d in args.directions:
            for r in radii:
                keep = images if (dem, str(d), str(r)) == (image_dem, image_d, image_r) else None
                rows += run_case(dem, z, cell, d, r, tools, args, rates, keep)
                write(rows)

    print()
    print(header + markdown(rows))
    dem_for_plot = next((d for d in args.dems if d in ("swiss", "slovenia1024")), args.dems[-1])
    plot_times(rows, args.out / "time_vs_radius.png", dem_for_plot, args.directions[0])
    if images:
        plot_svf(
            images,
            args.out / "svf_side_by_side.png",
            f"SVF, {DEMS[image_dem][1]}, D = {image_d}, R = {image_r} cells",
        )


if __name__ == "__main__":
    main()
