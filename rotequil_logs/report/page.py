"""The page layer: every HTML page rotequil-logs writes is rendered here.

One jinja2 environment (autoescaping on, templates shipped as package data),
one base template, plotly figures passed in as data. A page is built from

- :class:`PageFigure` values: a figure's JSON goes into a
  ``<script type="application/json">`` block (never into markup) with ``<``,
  ``>`` and ``&`` written as JSON escapes, so no string from a log can close
  the block;
- plotly.js, inlined once per page (the page opens offline);
- one small boot script that draws every figure from its data block.

The page carries a Content-Security-Policy ``<meta>`` that allows exactly
those two inline scripts (by SHA-256) and nothing from the network.

Text that plotly draws (titles, trace names, axis labels) is plotly's own
little markup language; strings that come from a log or a config go through
:func:`plotly_text` first so they are shown as text.

plotly is imported only where a plotly ``Figure`` is serialised
(:func:`figure_data`; the report's own figures are specs, see
:mod:`.plotly_json`), and jinja2 when the first page is rendered.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import TYPE_CHECKING, Any

from markupsafe import Markup

if TYPE_CHECKING:  # pragma: no cover
    import jinja2

__all__ = [
    "PageFigure",
    "content_security_policy",
    "json_for_script",
    "plotly_js",
    "plotly_text",
    "prepare_page",
    "render_page",
    "render_page_bytes",
]


@dataclass(frozen=True, slots=True)
class PageFigure:
    """One plotly figure on a page.

    Attributes
    ----------
    div_id : str
        The id of the ``<div>`` it is drawn in (letters, digits, ``-``, ``_``).
    figure : dict
        The figure as plotly JSON data (``{"data": [...], "layout": {...}}``),
        e.g. from :func:`figure_data`.
    caption : str
        Text under the figure (escaped like every string).
    height_px : int or None
        Height of the div; ``None`` takes the layout's height.
    """

    div_id: str
    figure: Mapping[str, Any]
    caption: str = ""
    height_px: int | None = None
    config: Mapping[str, Any] = field(default_factory=lambda: {"displaylogo": False, "responsive": True})

    def __post_init__(self) -> None:
        if not self.div_id or not all(c.isalnum() or c in "-_" for c in self.div_id):
            raise ValueError(f"figure div id {self.div_id!r} must be letters, digits, '-' or '_'")


def figure_data(fig: Any) -> dict[str, Any]:
    """A plotly ``Figure`` as JSON data (numpy arrays compactly encoded by plotly).

    Parameters
    ----------
    fig : plotly.graph_objects.Figure
        The figure.

    Returns
    -------
    dict
        ``{"data": [...], "layout": {...}}``, ready for :class:`PageFigure`.
    """
    import plotly.io as pio

    data: dict[str, Any] = json.loads(pio.to_json(fig, validate=False, engine="json"))
    return data


def plotly_text(text: object) -> str:
    """``text`` escaped for a place where plotly interprets its HTML-like markup.

    plotly turns ``<b>``, ``<br>``, ``<a href>`` and entities in titles, trace
    names and hover labels into formatting; escaping ``&``, ``<`` and ``>``
    makes a name from a log show literally.

    Examples
    --------
    >>> plotly_text("<img src=x onerror=alert(1)>")
    '&lt;img src=x onerror=alert(1)&gt;'
    """
    return html.escape(str(text), quote=False)


def json_for_script(value: Any) -> Markup:
    """``value`` as JSON safe inside a ``<script type="application/json">`` block.

    ``<``, ``>`` and ``&`` become ``\\u003c``, ``\\u003e`` and ``\\u0026``
    (and the JavaScript line separators U+2028/2029 their escapes): JSON
    parsers read them back unchanged, and no string can end the block.
    NaN and infinities become ``null``.
    """
    text = json.dumps(_finite(value), ensure_ascii=False, separators=(",", ":"), allow_nan=False)
    for raw, esc in (
        ("&", "\\u0026"),
        ("<", "\\u003c"),
        (">", "\\u003e"),
        ("\u2028", "\\u2028"),
        ("\u2029", "\\u2029"),
    ):
        text = text.replace(raw, esc)
    return Markup(text)  # escaped just above; JSON inside a data block


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if value == value and value not in (float("inf"), float("-inf")) else None
    if isinstance(value, Mapping):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return _finite(value.item())
    return value


@cache
def _plotly_js_source() -> tuple[bytes, str]:
    """plotly.js as the page inlines it (UTF-8 bytes, as shipped) and its CSP source hash; read once."""
    import re

    from .plotly_json import package_data_bytes

    raw = package_data_bytes("plotly.min.js")
    if re.search(rb"</script", raw, re.IGNORECASE):  # pragma: no cover - would break out of the inline block
        raise RuntimeError("the installed plotly.js contains '</script' and cannot be inlined")
    return raw, _sha256_of(raw)


def plotly_js() -> str:
    """The plotly.js bundle shipped with the installed plotly (inlined once per page).

    What ``plotly.offline.get_plotlyjs()`` gives, read without importing plotly.
    """
    return _plotly_js_source()[0].decode("utf-8")


@cache
def _boot_js() -> str:
    return resources.files("rotequil_logs.report").joinpath("templates/boot.js").read_text(encoding="utf-8")


def _sha256_of(data: bytes) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(data).digest()).decode("ascii") + "'"


def _policy(script_hashes: Sequence[str]) -> str:
    return (
        "default-src 'none'; "
        f"script-src {' '.join(script_hashes)}; "
        "style-src 'unsafe-inline'; "
        "img-src data: blob:; "
        "font-src data:; "
        "connect-src 'none'; "
        "base-uri 'none'; "
        "form-action 'none'"
    )


def content_security_policy(scripts: Sequence[str]) -> str:
    """The page's Content-Security-Policy: only ``scripts`` (inline, by hash) run; no network at all.

    Styles may be inline (plotly sets them as it draws); images and fonts only
    from ``data:``/``blob:`` URLs (the modebar's PNG export); no fetch, no
    frames, no forms, no base URL.

    Parameters
    ----------
    scripts : sequence of str
        The exact text of every inline ``<script>`` that must run.
    """
    return _policy([_sha256_of(s.encode("utf-8")) for s in scripts])


@cache
def _environment() -> jinja2.Environment:
    import jinja2  # here: a worker process that builds figures never renders a page

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("rotequil_logs.report", "templates"),
        autoescape=True,  # every template, whatever its suffix
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["num"] = _num
    env.filters["ci"] = _ci
    env.filters["tojson_script"] = json_for_script
    return env


def _num(value: float | None, spec: str = ".3g", unit: str = "") -> str:
    """A number for a table cell; ``n/a`` for None/NaN."""
    if value is None or value != value:
        return "n/a"
    text = format(value, spec)
    return f"{text} {unit}" if unit else text


def _ci(value: Sequence[float] | None, spec: str = ".3g", unit: str = "") -> str:
    """A ``(low, high)`` interval for a table cell; ``n/a`` for None."""
    if value is None or len(value) != 2:
        return "n/a"
    text = f"{_num(value[0], spec)} – {_num(value[1], spec)}"
    return f"{text} {unit}" if unit else text


def prepare_page(template: str) -> None:
    """Load now what :func:`render_page` of ``template`` loads on first use (plotly.js, the compiled template).

    Both are cached for the process, so the page renders the same; a caller
    waiting for figures from worker processes calls this meanwhile.
    """
    _plotly_js_source()
    _environment().get_template(template)


def render_page(
    template: str,
    *,
    title: str,
    figures: Sequence[PageFigure] = (),
    data: Mapping[str, Any] | None = None,
    **context: Any,
) -> str:
    """Render ``template`` (which extends ``base.html.j2``) to one self-contained HTML document.

    The text of :func:`render_page_bytes` (same arguments), which is what
    the commands write.

    Returns
    -------
    str
        The HTML document.
    """
    return render_page_bytes(template, title=title, figures=figures, data=data, **context).decode("utf-8")


def render_page_bytes(
    template: str,
    *,
    title: str,
    figures: Sequence[PageFigure] = (),
    data: Mapping[str, Any] | None = None,
    **context: Any,
) -> bytes:
    """Render ``template`` (which extends ``base.html.j2``) to one self-contained HTML document, UTF-8.

    The template is rendered with a one-off token where plotly.js goes and
    the bundle's bytes are put in its place, as read: the 4.8 MB bundle holds
    a few characters beyond Latin-1, and as Python text it (and the whole
    page with it) would take 2 bytes a character and be copied several times.

    Parameters
    ----------
    template : str
        A template of the package (``campaign.html.j2``, ...).
    title : str
        The page title (escaped).
    figures : sequence of PageFigure
        Drawn by the boot script; ``figures[div_id]`` in the template. Ids must be unique.
    data : mapping, optional
        Extra machine-readable data, put in ``<script type="application/json"
        id="page-data">`` (the numbers behind the page's tables).
    **context
        Further template variables (escaped when rendered).

    Returns
    -------
    bytes
        The HTML document, UTF-8.
    """
    import uuid

    ids = [f.div_id for f in figures]
    if len(set(ids)) != len(ids):
        raise ValueError(f"figure ids must be unique on a page: {ids}")
    boot = _boot_js()
    hashes = [_sha256_of(boot.encode("utf-8"))]
    js, token = b"", ""
    if figures:
        js, js_hash = _plotly_js_source()
        hashes.insert(0, js_hash)
        token = f"plotly-js-{uuid.uuid4().hex}"  # in no log, config or figure: it is new
    text = (
        _environment()
        .get_template(template)
        .render(
            title=title,
            figures={f.div_id: f for f in figures},
            figure_list=list(figures),
            page_data=data if data is not None else {},
            plotly_js=Markup(token),  # where the bundled library goes (checked not to contain '</script')
            boot_js=Markup(boot),  # our own file
            csp=_policy(hashes),
            **context,
        )
    )
    if not token:
        return text.encode("utf-8")
    head, found, tail = text.partition(token)
    if not found or token in tail:  # pragma: no cover - the base template places it exactly once
        raise RuntimeError(f"template {template!r} must place plotly.js exactly once")
    return b"".join((head.encode("utf-8"), js, tail.encode("utf-8")))
