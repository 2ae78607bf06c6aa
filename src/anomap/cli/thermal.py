"""``anomap thermal``: a thermal image file to a float32 °C TIFF (or CSV)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from anomap.cli.common import finite_float, guard_outputs

_HELP = {
    "file": "FLIR radiometric JPEG or .fff, 16-bit TLinear PNG/TIFF (centikelvin), float TIFF, "
    "CSV, or an 8-bit palette image (with --palette, --t-min-c, --t-max-c).",
    "--out": "Write °C here: .tiff (float32) or .csv.",
    "--emissivity": "Object emissivity (0, 1].",
    "--reflected-temp-c": "Reflected apparent temperature, °C.",
    "--distance-m": "Object distance, m.",
    "--humidity": "Relative humidity, % (0-100).",
    "--atmospheric-temp-c": "Air temperature, °C.",
    "--window-temp-c": "External IR window temperature, °C.",
    "--window-transmission": "External IR window transmission (0, 1].",
    "--palette": "Colour map of a palette image: grey, black_hot, iron, rainbow, jet, inferno, "
    "turbo, ... (_r reverses).",
    "--t-min-c": "Palette scale: the coldest colour, °C.",
    "--t-max-c": "Palette scale: the hottest colour, °C.",
    "--kelvin": "Float TIFF/CSV values are kelvin, not °C.",
    "--defects": "Segment thermal defects (IR-SfM: Otsu, sliding windows, Canny; hot and cold) "
    "and write them here as JSON (contours in pixels, °C, contrast).",
    "--overlay": "PNG of the defect contours on --visible (or on the thermogram in iron).",
    "--visible": "The visible image the overlay is drawn on.",
    "--homography": "Text file with the 3x3 thermal-to-visible homography [a b c; d e f; g h i] "
    "(the first matrix in the file).",
}
Num = float | None
In = Path | None


def _opt(*flags: str, num: bool = False) -> Any:
    """The option ``flags`` with its help; ``num``: a finite float (no NaN/inf)."""
    return typer.Option(*flags, help=_HELP[flags[0]], parser=finite_float if num else None)


def thermal(
    file: Annotated[Path, typer.Argument(help=_HELP["file"])],
    out: Annotated[In, _opt("--out", "-o")] = None,
    emissivity: Annotated[Num, _opt("--emissivity", num=True)] = None,
    reflected_temp_c: Annotated[Num, _opt("--reflected-temp-c", num=True)] = None,
    distance_m: Annotated[Num, _opt("--distance-m", num=True)] = None,
    humidity: Annotated[Num, _opt("--humidity", num=True)] = None,
    atmospheric_temp_c: Annotated[Num, _opt("--atmospheric-temp-c", num=True)] = None,
    window_temp_c: Annotated[Num, _opt("--window-temp-c", num=True)] = None,
    window_transmission: Annotated[Num, _opt("--window-transmission", num=True)] = None,
    palette: Annotated[str | None, _opt("--palette")] = None,
    t_min_c: Annotated[Num, _opt("--t-min-c", num=True)] = None,
    t_max_c: Annotated[Num, _opt("--t-max-c", num=True)] = None,
    kelvin: Annotated[bool, _opt("--kelvin")] = False,
    defects: Annotated[In, _opt("--defects")] = None,
    overlay: Annotated[In, _opt("--overlay")] = None,
    visible: Annotated[In, _opt("--visible")] = None,
    homography: Annotated[In, _opt("--homography")] = None,
) -> None:
    """Convert FILE to temperatures in °C and print its size, min/mean/max and camera;
    FLIR files use their own emissivity, distance, humidity etc. unless given here."""
    from anomap.jobs.thermal import ThermalOverrides, run_thermal

    outputs = {"temperature image": out, "defects file": defects, "overlay": overlay}
    guard_outputs(outputs, inputs=[file, visible, homography])
    result = run_thermal(
        file, out=out, defects=defects, overlay=overlay, visible=visible, homography=homography,
        overrides=ThermalOverrides(
            emissivity=emissivity, reflected_temp_c=reflected_temp_c, distance_m=distance_m,
            relative_humidity_pct=humidity, atmospheric_temp_c=atmospheric_temp_c,
            window_temp_c=window_temp_c, window_transmission=window_transmission, palette=palette,
            t_min_c=t_min_c, t_max_c=t_max_c, float_units="kelvin" if kelvin else "celsius",
        ),
    )  # fmt: skip
    sys.stdout.write(result.text())
