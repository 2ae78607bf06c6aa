"""anomap: robotic inspection recordings to a to-scale 3D map of every fault.

The package is laid out by the stages of the pipeline (see docs/architecture.md):
``core`` (typed records and shared math), ``config`` (pydantic models), ``io`` (recordings, point
clouds, trajectories), ``sim`` (simulator) and ``cli`` (thin typer commands).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("anomap")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
