"""Sphinx configuration of the API reference (``make docs``): built from the docstrings.

autodoc reads the installed package, napoleon the Google-style sections (``Args:``,
``Returns:``, ``Examples:``), autosummary writes one page per subpackage and per module
(``generated/``, rebuilt on every run, git-ignored), so that a new module is documented
without editing these sources.
"""

import os
import sys

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))

import torchrl_bier  # noqa: E402

project = "torchrl-bier"
author = "torchrl-bier contributors"
release = version = torchrl_bier.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]
templates_path = ["_templates"]
exclude_patterns = ["_build"]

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

html_theme = "alabaster"
html_title = f"torchrl-bier {release}: API reference"
html_theme_options = {"description": "BIER replay for TorchRL, the RexROV2 task, SAC"}
