"""Sphinx configuration of the documentation site (``make docs``): the guides and the reference.

The guides are the Markdown files of ``docs/`` themselves, read by MyST (each stays one file,
readable on the repository's web view too); the getting-started page and the experiments
guide include ``README.md`` and ``experiments/README.md``. The reference is built from the
docstrings: autodoc reads the package, napoleon the Google-style sections (``Args:``,
``Returns:``, ``Examples:``), autosummary writes one page per module (``api/generated/``,
rebuilt on every run, git-ignored), listed by concept in ``api/*.rst`` (tests/test_docs_site.py
checks that every module of the package is listed). ``_ext/site_links.py`` turns a
docstring's ``:guide:`docs/<page>.md#<section>``` and a guide's link to a repository file
that the site shows (``README.md``, ``experiments/README.md``) into links to those pages.
Nothing is fetched: no intersphinx, no remote theme assets.
"""

import os
import sys

DOCS = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.abspath(os.path.join(DOCS, "..")))
sys.path.insert(0, os.path.join(DOCS, "_ext"))

import torchrl_bier  # noqa: E402

project = "torchrl-bier"
author = "torchrl-bier contributors"
project_copyright = "torchrl-bier contributors"
release = version = torchrl_bier.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "site_links",
]
templates_path = ["_templates"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "**/.ipynb_checkpoints"]


def _untitled(folder: str) -> list[str]:
    """The Markdown files under ``folder`` that do not open with a ``# title``: the per-run
    tables and report parts the scripts write, which the guides link as files (downloads)
    rather than as pages."""
    out = []
    for root, _, files in os.walk(os.path.join(DOCS, folder)):
        for name in sorted(files):
            path = os.path.join(root, name)
            if name.endswith(".md"):
                with open(path, encoding="utf-8") as f:
                    first = next((line for line in f if line.strip()), "")
                if not first.startswith("# "):
                    out.append(os.path.relpath(path, DOCS).replace(os.sep, "/"))
    return out


# the files the scripts write under results/ and benchmarks/: those with a title are pages
# (listed by result-files.md), the others are linked as files
exclude_patterns += _untitled("results") + _untitled("benchmarks")

# ---------------------------------------------------------------------------- the guides
# every heading gets GitHub's anchor, so ``[..](design-notes.md#envs-pid)`` resolves here
# as it does on the repository's web view; a link to a missing anchor is a warning (-W: an
# error)
myst_heading_anchors = 6
myst_enable_extensions = ["dollarmath"]
# the repository pages that the site shows under another name (see _ext/site_links.py)
site_repository_pages = {
    "README.md": "getting-started",
    "experiments/README.md": "experiments",
}

# ------------------------------------------------------------------------- the reference
autosummary_generate = True
autosummary_generate_overwrite = True
autosummary_imported_members = False
autodoc_default_options = {
    # only what a module defines: the re-exports of the packages and the names a module
    # imports into its __all__ are documented once, where they are defined
    "members": True,
    "ignore-module-all": True,
    "show-inheritance": True,
    "member-order": "bysource",
}
# a method without a docstring of its own is not documented with its base's (Gymnasium's
# and TorchRL's docstrings are not written for this build)
autodoc_inherit_docstrings = False
autodoc_class_signature = "separated"
napoleon_google_docstring = True
# ``Attributes:`` sections as fields, not as second descriptions of the members autodoc
# documents anyway
napoleon_use_ivar = True
# ``Keyword Args:`` as a plain list (as :keyword: fields a name such as ``linear_damping``
# becomes a cross-reference, ambiguous where two classes have that attribute)
napoleon_use_keyword = False
napoleon_numpy_docstring = False
napoleon_use_rtype = False

# -------------------------------------------------------------------------------- HTML
html_theme = "alabaster"
html_title = f"torchrl-bier {release}"
html_short_title = "torchrl-bier"
html_static_path = ["_static"]
html_css_files = ["site.css"]
html_theme_options = {
    "description": f"BIER replay for TorchRL, the RexROV2 task, SAC. Version {release}.",
    "fixed_sidebar": False,
    "show_powered_by": True,
    "page_width": "1100px",
    "sidebar_width": "250px",
}
html_sidebars = {
    "**": ["about.html", "navigation.html", "relations.html", "searchbox.html"]
}
html_show_sourcelink = False
html_copy_source = False


def _drop_unreadable_viewcode_modules(app):
    """viewcode lists in its module index the modules whose source it could not read (the
    ``namedtuple_<name>`` module of a ``NamedTuple``'s generated ``__new__``), with links to
    pages it does not write: forget them before it writes the pages."""
    modules = getattr(app.env, "_viewcode_modules", {})
    for name in [name for name, entry in modules.items() if not entry]:
        del modules[name]
    return []


def setup(app):
    app.connect("html-collect-pages", _drop_unreadable_viewcode_modules, priority=400)
