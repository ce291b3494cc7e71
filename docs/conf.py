# Configuration of the Sphinx documentation builder, after stable-baselines3's docs/conf.py.
# Build: `make docs` (sphinx-build -W --keep-going -b html docs docs/_build/html).
import os
import re
import sys

# The package is imported from the source tree, so the API pages show the docstrings of this checkout
sys.path.insert(0, os.path.abspath(".."))

with open(os.path.join(os.path.dirname(__file__), "..", "sb3_morl", "version.txt")) as file_handler:
    __version__ = file_handler.read().strip()

project = "sb3-morl"
copyright = "2026, sb3-morl contributors"
author = "sb3-morl contributors"
version = __version__
release = __version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_parser",
]

# Guides are Markdown (MyST) so that they read on GitHub too; API pages are reStructuredText, as SB3's
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
master_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
pygments_style = "sphinx"

# Links to headings of other guides ([text](hpr.md#how-hpr-here-differs-from-the-paper))
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_default_options = {"show-inheritance": True}

html_theme = "sphinx_rtd_theme"
html_static_path = ["_static"]
html_title = f"sb3-morl {__version__}"


# The guides link to files of the repository outside docs/ (benchmarks/results/*/RUN.md, ...), so that they read on
# GitHub. MyST would look for a document there and warn; in the HTML site such a link becomes a download of the file.
_REPO_MARKDOWN_LINK = re.compile(r"(?<!!)\[([^\]]+)\]\(([^)\s#:]+\.md)\)")


def _repo_markdown_links_as_downloads(app, docname: str, source: list[str]) -> None:
    if not str(app.env.doc2path(docname)).endswith(".md"):
        return
    doc_dir = os.path.dirname(os.path.join(app.srcdir, docname))

    def to_download(match: re.Match) -> str:
        text, target = match.groups()
        path = os.path.normpath(os.path.join(doc_dir, target))
        if path.startswith(os.path.normpath(app.srcdir) + os.sep) or not os.path.isfile(path):
            return match.group(0)  # a guide (resolved by MyST) or a missing file (MyST warns)
        label = text.replace("`", "")  # a role's text cannot hold backticks
        return f"{{download}}`{label} <{target}>`"

    source[0] = _REPO_MARKDOWN_LINK.sub(to_download, source[0])


def setup(app) -> None:
    app.connect("source-read", _repo_markdown_links_as_downloads)
