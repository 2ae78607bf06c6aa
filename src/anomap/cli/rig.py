"""``anomap rig``: write and check rig files."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import guard_output

app = typer.Typer(
    help="Rig files: which sensor is on which topic, units, calibration.", no_args_is_help=True
)


@app.command("init")
def init(
    recording: Annotated[Path, typer.Argument(help="Recording to draft the rig from.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Rig file to write.")] = Path("rig.yaml"),
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing rig file.")] = False,
    base_frame: Annotated[str, typer.Option(help="The robot body frame.")] = "base_link",
) -> None:
    """Write a draft rig from the topics, types and encodings RECORDING holds."""
    from anomap.errors import InputError
    from anomap.io.recording import open_recording
    from anomap.io.yamlfile import save_yaml
    from anomap.rig.draft import draft_rig

    guard_output(out, inputs=[recording], folder=False, what="rig file")
    if out.exists() and not force:
        msg = f"{out} exists; pass --force to overwrite it or --out to write elsewhere"
        raise InputError(msg)
    with open_recording(recording) as rec:
        draft = draft_rig(rec, base_frame=base_frame)
    header = "\n".join(
        [f"# anomap rig drafted from {recording}; check every guess (docs/rig.md)"]
        + [f"#   {note}" for note in draft.notes]
    )
    save_yaml(out, draft.rig.to_yaml_dict(), header=header)
    typer.echo(f"wrote {out} with {len(draft.rig.sensors)} sensors")
    for note in draft.notes:
        typer.echo(f"  {note}")
