"""The `hfao` command line: `hfao demo` and `hfao compute`.

Errors a user can fix (bad options, unreadable input, an existing output) end
with one line ``hfao: error: ...`` on stderr and exit status 2, no traceback.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import click

from . import __version__, _backends, api, io, preview

#: CLI spellings of `hfao.QUANTITIES`, with hyphens as options usually have.
CLI_QUANTITIES = {name.replace("_", "-"): name for name in api.QUANTITIES}

BACKEND_CHOICES = ("auto", "cpu", "reference", "cuda")

_EXIT_USAGE = 2  # bad options or input: the user can fix it
_EXIT_FAILURE = 1  # the run itself failed (out of memory, cannot write, interrupted)


def _one_line(message: str) -> str:
    return " ".join(str(message).split())


class _Error(click.ClickException):
    """A one-line error with its exit status."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(message)
        self.exit_code = exit_code


def _fail(message: str, code: int = _EXIT_USAGE):
    raise _Error(message, code)


def _os_message(err: OSError) -> str:
    """'path: reason' for an OSError, whether raised by the system or by hfao.io."""
    if err.filename is not None and err.strerror:
        return f"{err.filename}: {err.strerror}"
    return str(err)


class _Group(click.Group):
    """A click group whose errors are single lines (click's own span three)."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            rv = super().main(
                args, prog_name or "hfao", complete_var, standalone_mode=False, **extra
            )
        except click.exceptions.NoArgsIsHelpError as err:
            err.show()
            rv = _EXIT_USAGE
        except click.UsageError as err:
            hint = f" (see '{err.ctx.command_path} --help')" if err.ctx is not None else ""
            message = _one_line(err.format_message()).rstrip(".")
            click.echo(f"hfao: error: {message}{hint}", err=True)
            rv = _EXIT_USAGE
        except click.ClickException as err:
            click.echo(f"hfao: error: {_one_line(err.format_message())}", err=True)
            rv = err.exit_code
        except click.Abort:
            click.echo("hfao: interrupted", err=True)
            rv = _EXIT_FAILURE
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)


class _CellSize(click.ParamType):
    """``DX`` or ``DX,DY``: positive finite numbers."""

    name = "DX[,DY]"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        parts = str(value).split(",")
        try:
            sizes = tuple(float(p) for p in parts)
        except ValueError:
            self.fail(f"{value!r} is not a number or a pair DX,DY", param, ctx)
        if len(sizes) not in (1, 2) or not all(math.isfinite(s) and s > 0 for s in sizes):
            self.fail(f"{value!r} must be one or two positive numbers, e.g. 1 or 30,20", param, ctx)
        return sizes if len(sizes) == 2 else (sizes[0], sizes[0])


def _backend_name(backend: str) -> str:
    """What `backend` resolves to here, for the report ('auto' -> 'cpu', ...)."""
    try:
        return _backends.resolve(backend)
    except ValueError as err:
        raise click.BadParameter(str(err), param_hint="'--backend'") from None


def _run_compute(source, z, names, **kwargs) -> tuple[dict, float]:
    """`api.compute` timed, its complaints about `source` turned into one-line errors."""
    start = time.perf_counter()
    try:
        out = api.compute(z, names, **kwargs)
    except (ValueError, TypeError) as err:
        _fail(f"{source}: {err}")
    except MemoryError:
        _fail(f"{source}: out of memory for {z.shape[0]} x {z.shape[1]} cells", _EXIT_FAILURE)
    return out, time.perf_counter() - start


_backend_option = click.option(
    "--backend",
    type=click.Choice(BACKEND_CHOICES),
    default="auto",
    show_default=True,
    help="Where to compute: 'cpu' (OpenMP), 'cuda' (GPU, if this build has it), "
    "'reference' (brute-force float64 ray march; slow, for checking), 'auto' (cuda if "
    "usable, else cpu).",
)
_directions_option = click.option(
    "--directions",
    type=click.IntRange(min=1),
    default=64,
    show_default=True,
    help="Number of azimuths D, evenly spaced clockwise from north.",
)
_threads_option = click.option(
    "--threads",
    type=click.IntRange(min=1),
    default=None,
    help="CPU threads [default: the OpenMP default, OMP_NUM_THREADS].",
)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="hfao", message="%(prog)s %(version)s")
def cli():
    """Horizon-based lighting of height fields: sky-view factor, ambient occlusion,
    openness, bent normals, horizon angles and sun shadows.

    Exit status: 0 success, 1 the run failed, 2 bad options or input.
    """


@cli.command(short_help="Compute svf and ao of the shipped LiDAR tile and write PNGs.")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default="hfao-demo",
    show_default=True,
    help="Directory for svf.png, ao.png and preview.png (created if missing; "
    "those three files are replaced if present).",
)
@_directions_option
@_backend_option
@_threads_option
def demo(out_dir: Path, directions: int, backend: str, threads: int | None):
    """Compute sky-view factor and ambient occlusion of the shipped 1 m LiDAR tile
    and write them, with a shaded-relief preview, as PNG images.
    """
    started = time.perf_counter()
    resolved = _backend_name(backend)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        _fail(f"cannot create {out_dir}: {_os_message(err)}", _EXIT_FAILURE)
    z, meta = io.load_demo()
    dx, dy = meta["cell_size"]
    click.echo(f"input:      {meta['path']}")
    click.echo(
        f"            {z.shape[1]} x {z.shape[0]} cells of {dx:g} m, {meta['crs']}, "
        f"heights {float(z.min()):.1f}..{float(z.max()):.1f} m"
    )
    out, seconds = _run_compute(
        "demo terrain",
        z,
        ("svf", "ao"),
        cell_size=(dx, dy),
        directions=directions,
        backend=backend,
        threads=threads,
    )
    click.echo(
        f"computed:   svf, ao in one call, {directions} directions, backend {resolved}"
        f"{f', {threads} threads' if threads else ''}: {seconds:.2f} s"
    )
    images = {
        "svf.png": preview.add_colorbar(
            preview.quantity_image(out["svf"], 0.0, 1.0), 0.0, 1.0, label="sky-view factor"
        ),
        "ao.png": preview.add_colorbar(
            preview.quantity_image(out["ao"], 0.0, 1.0), 0.0, 1.0, label="ambient occlusion"
        ),
        "preview.png": preview.add_scale_bar(
            preview.shaded_relief(z, cell_size=(dx, dy), light=out["ao"]), dx
        ),
    }
    try:
        for name, rgb in images.items():
            preview.save_png(out_dir / name, rgb, overwrite=True)
    except OSError as err:
        _fail(f"cannot write to {out_dir}: {_os_message(err)}", _EXIT_FAILURE)
    click.echo(f"wrote:      {', '.join(str(out_dir / n) for n in images)}")
    click.echo("            (preview.png: hillshade from the north-west times ambient occlusion)")
    click.echo(f"data:       {meta['attribution']}")
    click.echo(f"total time: {time.perf_counter() - started:.2f} s")


def _check_sun(quantity: str, azimuth, elevation, radius) -> None:
    given = [
        o
        for o, v in (
            ("--sun-azimuth-deg", azimuth),
            ("--sun-elevation-deg", elevation),
            ("--sun-radius-deg", radius),
        )
        if v is not None
    ]
    if quantity == "shadow":
        if azimuth is None or elevation is None:
            raise click.UsageError(
                "--quantity shadow needs --sun-azimuth-deg and --sun-elevation-deg"
            )
    elif given:
        verb = "applies" if len(given) == 1 else "apply"
        raise click.UsageError(f"{' and '.join(given)} {verb} only to --quantity shadow")


@cli.command(short_help="Compute one quantity of a height-field file.")
@click.argument(
    "input_path", metavar="[INPUT]", required=False, type=click.Path(dir_okay=False, path_type=Path)
)
@click.option(
    "-i",
    "--input",
    "input_option",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Height field to read (.npy, 2-D, row 0 north); instead of INPUT.",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Result file to write (.npy, float32).",
)
@click.option(
    "-q",
    "--quantity",
    type=click.Choice(tuple(CLI_QUANTITIES)),
    default="svf",
    show_default=True,
    help="What to compute. svf and ao: 0..1, shape (rows, cols). openness and "
    "negative-openness: radians. horizon: horizon elevation in radians, shape "
    "(directions, rows, cols). bent-normals: unit (east, north, up), shape "
    "(rows, cols, 3). shadow: visible fraction of the sun disk, 0..1.",
)
@_directions_option
@click.option(
    "--cell-size",
    type=_CellSize(),
    default=None,
    help="Cell size in map units (metres if heights are in metres): DX, or DX,DY "
    "for east-west and north-south sizes [default: 1].",
)
@click.option(
    "--z-scale",
    type=float,
    default=1.0,
    show_default=True,
    help="Factor from height units to map units (e.g. 0.3048 for feet over metre "
    "cells, or vertical exaggeration).",
)
@_backend_option
@_threads_option
@click.option(
    "--near-field",
    type=click.IntRange(min=0),
    default=api.DEFAULT_NEAR_FIELD,
    show_default=True,
    help="Cells marched exactly from each cell before the line hulls take over "
    "(accuracy against speed; 0 uses the hulls alone).",
)
@click.option(
    "--sun-azimuth-deg",
    type=float,
    default=None,
    help="Sun azimuth for shadow, degrees clockwise from north (90 = east).",
)
@click.option(
    "--sun-elevation-deg",
    type=click.FloatRange(-90.0, 90.0),
    default=None,
    help="Sun elevation for shadow, degrees above the horizon.",
)
@click.option(
    "--sun-radius-deg",
    type=click.FloatRange(0.0, 45.0),
    default=None,
    help="Angular radius of the sun disk for shadow, degrees; 0 gives a hard "
    "0/1 shadow, the real sun is about 0.27 [default: 0].",
)
@click.option("--overwrite", is_flag=True, help="Replace OUTPUT if it exists.")
def compute(
    input_path,
    input_option,
    output,
    quantity,
    directions,
    cell_size,
    z_scale,
    backend,
    threads,
    near_field,
    sun_azimuth_deg,
    sun_elevation_deg,
    sun_radius_deg,
    overwrite,
):
    """Compute one quantity of the height field INPUT and write it to OUTPUT.

    \b
    Example:
      hfao compute dem.npy -o svf.npy --quantity svf --cell-size 1 --directions 64
    """
    if (input_path is None) == (input_option is None):
        raise click.UsageError("give the input once: as INPUT or as -i/--input")
    source = input_path if input_path is not None else input_option
    _check_sun(quantity, sun_azimuth_deg, sun_elevation_deg, sun_radius_deg)
    if not (math.isfinite(z_scale) and z_scale > 0):
        raise click.BadParameter(f"{z_scale!r} is not a positive number", param_hint="'--z-scale'")
    if sun_azimuth_deg is not None and not math.isfinite(sun_azimuth_deg):
        raise click.BadParameter(
            f"{sun_azimuth_deg!r} is not finite", param_hint="'--sun-azimuth-deg'"
        )
    # Check the output before the (possibly long) computation, not after it.
    if output.suffix.lower() not in io.WRITERS:
        raise click.BadParameter(
            f"{output}: cannot write {output.suffix or 'no extension'}; "
            f"supported: {', '.join(sorted(io.WRITERS))}",
            param_hint="'-o' / '--output'",
        )
    if output.exists() and not overwrite:
        _fail(f"{output}: already exists (use --overwrite to replace it)")
    if not output.parent.is_dir():
        _fail(f"{output.parent}: not an existing directory")
    resolved = _backend_name(backend)

    try:
        z, meta = io.read_height_field(source)
    except (OSError, ValueError) as err:
        _fail(_os_message(err) if isinstance(err, OSError) else str(err))
    if cell_size is None:
        cell_size = meta.get("cell_size") or (1.0, 1.0)

    name = CLI_QUANTITIES[quantity]
    sun = {}
    if name == "shadow":
        sun = dict(
            sun_azimuth=math.radians(sun_azimuth_deg % 360.0),
            sun_elevation=math.radians(sun_elevation_deg),
            sun_radius=math.radians(sun_radius_deg or 0.0),
        )
    out, seconds = _run_compute(
        source,
        z,
        (name,),
        cell_size=cell_size,
        directions=directions,
        z_scale=z_scale,
        backend=backend,
        threads=threads,
        near_field=near_field,
        **sun,
    )
    result = out[name]
    try:
        io.write_array(output, result, overwrite=overwrite)
    except FileExistsError:
        _fail(f"{output}: already exists (use --overwrite to replace it)")
    except OSError as err:
        _fail(f"cannot write {output}: {_os_message(err)}", _EXIT_FAILURE)
    dirs = "" if name == "shadow" else f", {directions} directions"
    click.echo(
        f"{output}: {quantity} {result.dtype} {'x'.join(map(str, result.shape))} from "
        f"{source} ({z.shape[1]} x {z.shape[0]} cells{dirs}, backend {resolved}, "
        f"{seconds:.2f} s)"
    )


def main(argv=None) -> None:
    """Console entry point (``hfao``)."""
    cli.main(args=argv, prog_name="hfao")


if __name__ == "__main__":
    main(sys.argv[1:])
