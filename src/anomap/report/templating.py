"""The product's HTML pages from the Jinja2 templates in ``report/templates/``.

The Python side prepares plain context data (already-formatted strings and numbers); the
templates hold all the markup. Autoescaping is on for every template (``*.html.j2``,
``*.svg.j2``), so text from recordings, rigs and findings is escaped where it lands, and
undefined variables are errors (StrictUndefined) rather than empty cells. The same templates are
meant for the web app (issue #14).

    render("report.html.j2", title=..., findings=[...])
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from jinja2 import Environment

__all__ = ["environment", "render"]


@cache
def environment() -> Environment:
    """The one Jinja2 environment of the package's templates (built on first use)."""
    # imported here, like the other libraries of one output, so `anomap --help` stays fast
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    return Environment(
        loader=PackageLoader("anomap.report", "templates"),
        # every template is markup: escape unless a name says otherwise (none does)
        autoescape=select_autoescape(enabled_extensions=("html", "svg", "j2"), default=True),
        undefined=StrictUndefined,
        # block tags on lines of their own leave no blank lines or indentation behind
        trim_blocks=True,
        lstrip_blocks=True,
    )


def render(template_name: str, /, **context: Any) -> str:
    """``template_name`` (relative to ``report/templates/``) rendered with ``context``, ending
    with one newline. Raises jinja2.UndefinedError naming a variable the template needs and
    ``context`` lacks."""
    return environment().get_template(template_name).render(**context).rstrip("\n") + "\n"
