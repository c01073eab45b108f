"""Render the site's LaTeX math as MathML at build time, so pages need no script.

Sphinx's default renderer, MathJax, loads a JavaScript library from a CDN when a page
is opened: the site would then show raw LaTeX offline (on a ship, behind a firewall)
and log a console error wherever the CDN cannot be reached. Browsers render MathML
Core natively, and docutils ships a LaTeX → MathML converter, so this renderer turns
every ``$...$`` and ``$$...$$`` into ``<math>`` markup when the site is built. LaTeX
that the converter does not understand is a build warning (an error under ``-W``)
naming the document and the formula.
"""

from __future__ import annotations

from typing import Any

from docutils import nodes
from docutils.utils.math import MathError
from docutils.utils.math.latex2mathml import tex2mathml
from sphinx.application import Sphinx
from sphinx.locale import _
from sphinx.util import logging
from sphinx.util.math import get_node_equation_number
from sphinx.writers.html5 import HTML5Translator

logger = logging.getLogger(__name__)


def _mathml(translator: HTML5Translator, node: nodes.Element, block: bool) -> str:
    latex = node.astext()
    try:
        return tex2mathml(latex, as_block=block)
    except MathError as error:
        logger.warning("math: cannot convert %r to MathML: %s", latex, error, location=node)
        return translator.encode(latex)


def visit_inline(translator: HTML5Translator, node: nodes.math) -> None:
    translator.body.append(translator.starttag(node, "span", "", CLASS="math"))
    translator.body.append(_mathml(translator, node, block=False) + "</span>")
    raise nodes.SkipNode


def visit_block(translator: HTML5Translator, node: nodes.math_block) -> None:
    translator.body.append(translator.starttag(node, "div", CLASS="math"))
    if node.get("number"):
        number = get_node_equation_number(translator, node)
        translator.body.append(f'<span class="eqno">({number})')
        translator.add_permalink_ref(node, _("Link to this equation"))
        translator.body.append("</span>")
    translator.body.append(_mathml(translator, node, block=True) + "</div>\n")
    raise nodes.SkipNode


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_html_math_renderer("mathml", (visit_inline, None), (visit_block, None))
    return {"parallel_read_safe": True, "parallel_write_safe": True}
