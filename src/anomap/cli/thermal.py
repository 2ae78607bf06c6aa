"""``anomap thermal``: a thermal image file to a float32 °C TIFF (or CSV)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import finite_float, guard_output


def thermal(
    file: Annotated[
        Path,
        typer.Argument(
            help="FLIR radiometric JPEG or .fff, 16-bit TLinear PNG/TIFF (centikelvin), float "
            "TIFF, CSV, or an 8-bit palette image (with --palette, --t-min-c, --t-max-c)."
        ),
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Write °C here: .tiff (float32) or .csv."),
    ] = None,
    emissivity: Annotated[
        float | None,
        typer.Option("--emissivity", help="Object emissivity (0, 1].", parser=finite_float),
    ] = None,
    reflected_temp_c: Annotated[
        float | None,
        typer.Option(
            "--reflected-temp-c", help="Reflected apparent temperature, °C.", parser=finite_float
        ),
    ] = None,
    distance_m: Annotated[
        float | None, typer.Option("--distance-m", help="Object distance, m.", parser=finite_float)
    ] = None,
    humidity: Annotated[
        float | None,
        typer.Option("--humidity", help="Relative humidity, % (0-100).", parser=finite_float),
    ] = None,
    atmospheric_temp_c: Annotated[
        float | None,
        typer.Option("--atmospheric-temp-c", help="Air temperature, °C.", parser=finite_float),
    ] = None,
    window_temp_c: Annotated[
        float | None,
        typer.Option(
            "--window-temp-c", help="External IR window temperature, °C.", parser=finite_float
        ),
    ] = None,
    window_transmission: Annotated[
        float | None,
        typer.Option(
            "--window-transmission",
            help="External IR window transmission (0, 1].",
            parser=finite_float,
        ),
    ] = None,
    palette: Annotated[
        str | None,
        typer.Option(
            "--palette",
            help="Colour map of a palette image: grey, black_hot, iron, rainbow, jet, inferno, "
            "turbo, ... (_r reverses).",
        ),
    ] = None,
    t_min_c: Annotated[
        float | None,
        typer.Option(
            "--t-min-c", help="Palette scale: the coldest colour, °C.", parser=finite_float
        ),
    ] = None,
    t_max_c: Annotated[
        float | None,
        typer.Option(
            "--t-max-c", help="Palette scale: the hottest colour, °C.", parser=finite_float
        ),
    ] = None,
    kelvin: Annotated[
        bool, typer.Option("--kelvin", help="Float TIFF/CSV values are kelvin, not °C.")
    ] = False,
    defects: Annotated[
        Path | None,
        typer.Option(
            "--defects",
            help="Segment thermal defects (IR-SfM: Otsu, sliding windows, Canny; hot and "
            "cold) and write them here as JSON (contours in pixels, °C, contrast).",
        ),
    ] = None,
    overlay: Annotated[
        Path | None,
        typer.Option(
            "--overlay",
            help="PNG of the defect contours on --visible (or on the thermogram in iron).",
        ),
    ] = None,
    visible: Annotated[
        Path | None, typer.Option("--visible", help="The visible image the overlay is drawn on.")
    ] = None,
    homography: Annotated[
        Path | None,
        typer.Option(
            "--homography",
            help="Text file with the 3x3 thermal-to-visible homography [a b c; d e f; g h i] "
            "(the first matrix in the file).",
        ),
    ] = None,
) -> None:
    """Convert FILE to temperatures in °C and print its size, min/mean/max and camera;
    FLIR files use their own emissivity, distance, humidity etc. unless given here."""
    import numpy as np

    from anomap.errors import InputError
    from anomap.io.thermal import ThermalOverrides, read_thermal
    from anomap.io.thermal.export import temperature_format_for_path, write_temperature

    palette_opts = (palette, t_min_c, t_max_c)
    if (visible is not None or homography is not None) and overlay is None:
        msg = "--visible and --homography are for the overlay; give --overlay OUT.png too"
        raise InputError(msg)
    if any(v is not None for v in palette_opts) and None in palette_opts:
        msg = "a palette image needs all of --palette, --t-min-c and --t-max-c"
        raise InputError(msg)
    outputs = {"temperature image": out, "defects file": defects, "overlay": overlay}
    for what, path in outputs.items():
        others = [p for p in outputs.values() if p is not path]
        guard_output(path, inputs=[file, visible, homography, *others], folder=False, what=what)
    fmt = temperature_format_for_path(out) if out is not None else None
    overrides = ThermalOverrides(
        emissivity=emissivity,
        reflected_temp_c=reflected_temp_c,
        distance_m=distance_m,
        relative_humidity_pct=humidity,
        atmospheric_temp_c=atmospheric_temp_c,
        window_temp_c=window_temp_c,
        window_transmission=window_transmission,
        palette=palette,
        t_min_c=t_min_c,
        t_max_c=t_max_c,
        float_units="kelvin" if kelvin else "celsius",
    )
    image = read_thermal(file, overrides=overrides)
    temp = image.temperature_c
    finite = temp[np.isfinite(temp)]
    h, w = image.shape
    camera = image.metadata.camera_model.strip() or "camera unknown"
    stats = (
        f"min {finite.min():.2f} / mean {finite.mean():.2f} / max {finite.max():.2f} °C"
        if finite.size
        else "no valid pixels"
    )
    line = f"{file.name}: {w}x{h} {image.source}, {camera}, {stats}"
    if out is not None:
        write_temperature(out, temp, format=fmt)
        line += f" -> {out}"
    typer.echo(line)
    if defects is not None or overlay is not None:
        from anomap.thermal_defects import thermal_defect_outputs

        found, drawn = thermal_defect_outputs(
            temp, visible=visible, homography=homography, overlay=overlay is not None
        )
        if defects is not None:
            from anomap.io.thermal.export import write_defects_json

            records = [d.to_json() for d in found]
            write_defects_json(defects, records, source=str(file), shape=temp.shape)
        if overlay is not None and drawn is not None:
            from anomap.io.thermal.export import write_png

            write_png(overlay, drawn)
        hot = sum(d.kind == "hot" for d in found)
        where = ", ".join(str(p) for p in (defects, overlay) if p is not None)
        typer.echo(f"{len(found)} thermal defects ({hot} hot, {len(found) - hot} cold) -> {where}")
