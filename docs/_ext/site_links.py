"""The site's links to its own pages from where a path to a repository file is written.

* ``:guide:`docs/design-notes.md#envs-pid``` in a docstring (or
  ``:guide:`the PID's notes <docs/design-notes.md#envs-pid>```): a link to that section of
  the guide, resolved like a guide's Markdown link ``[..](design-notes.md#envs-pid)``, so a
  missing page or heading anchor is a warning (``make docs`` runs with ``-W``: an error). In
  ``help()`` the pointer still reads as the path of the file on the repository.
* A guide's link to a repository file that the site shows under another name
  (``site_repository_pages`` in conf.py: ``README.md`` is the getting-started page,
  ``experiments/README.md`` the experiments guide) becomes a link to that page; a relative
  link is read from the file it is written in, so the links of the README, included in
  the getting-started page, resolve as they do on the repository's web view.
* ``.. cli-help::``: the ``--help`` text of ``torchrl-bier`` and of each of its commands,
  from :func:`torchrl_bier.cli.build_parser`.
"""

from __future__ import annotations

import argparse
import os
import posixpath

from docutils import nodes
from sphinx import addnodes
from sphinx.transforms import SphinxTransform
from sphinx.util.docutils import SphinxDirective, SphinxRole

#: The folder of the repository that holds the site's sources.
SOURCE_FOLDER = "docs/"


def _doc_reference(
    *, docname: str, anchor: str | None, refdoc: str, text: str | None
) -> addnodes.pending_xref:
    """A reference to ``docname#anchor`` that MyST's resolver checks and resolves."""
    ref = addnodes.pending_xref(
        refdomain="doc",
        reftype="myst",
        reftarget=docname,
        reftargetid=anchor or None,
        refdoc=refdoc,
        refexplicit=text is not None,
    )
    ref += nodes.inline(text or "", text or "", classes=["xref", "myst"])
    return ref


class GuideRole(SphinxRole):
    """``:guide:`docs/<page>.md#<anchor>```, optionally with a title:
    ``:guide:`text <docs/<page>.md#<anchor>>```."""

    def run(self):
        title, target = self.text, self.text
        if self.text.endswith(">") and " <" in self.text:
            title, _, target = self.text[:-1].rpartition(" <")
        else:
            title = None
        path, _, anchor = target.partition("#")
        docname = None
        if path.startswith(SOURCE_FOLDER) and path.endswith(".md"):
            docname = path[len(SOURCE_FOLDER) : -len(".md")]
        if docname not in self.env.found_docs:
            msg = self.inliner.reporter.error(
                f"guide: {target!r} is not a page of the site "
                f"(a docs/<page>.md path, with an optional #anchor)",
                line=self.lineno,
            )
            return [self.inliner.problematic(self.rawtext, self.rawtext, msg)], [msg]
        if title is None:
            page = posixpath.basename(docname).replace("-", " ")
            title = f"{page}: {anchor}" if anchor else page
        ref = _doc_reference(
            docname=docname, anchor=anchor, refdoc=self.env.docname, text=title
        )
        ref.source, ref.line = self.get_source_info()
        return [ref], []


class RepositoryLinks(SphinxTransform):
    """Links to a repository file that the site shows as one of its pages, read relative
    to the file they are written in (see the module docstring)."""

    # after MyST has rendered the links, before Sphinx collects the downloads
    default_priority = 500

    def _page(self, node: nodes.Element, target: str) -> str | None:
        source = node.source or self.env.doc2path(self.env.docname)
        path = os.path.normpath(os.path.join(os.path.dirname(source), target))
        repo = os.path.dirname(os.path.normpath(str(self.env.srcdir)))
        rel = os.path.relpath(path, repo).replace(os.sep, "/")
        pages = self.config.site_repository_pages
        if rel in pages:
            return pages[rel]
        docname = self.env.path2doc(path)
        return docname if docname in self.env.found_docs else None

    def apply(self, **kwargs) -> None:
        for node in list(self.document.findall(addnodes.download_reference)):
            if node.get("reftype") == "myst":
                self._replace(node, node["reftarget"], None)
        for node in list(self.document.findall(addnodes.pending_xref)):
            if node.get("reftype") != "myst":
                continue
            if node.get("myst_link_uri"):  # a path that is no file from here
                path, _, anchor = node["reftarget"].partition("#")
                self._replace(node, path, anchor, download=True)
            elif (
                node.get("refdomain") == "doc"
                and node["reftarget"] not in self.env.found_docs
            ):  # a Markdown file that is not a page: outside docs/, or excluded
                target = node["reftarget"] + ".md"
                if not os.path.isabs(target):
                    target = os.path.join(str(self.env.srcdir), target)
                self._replace(node, target, node.get("reftargetid"), download=True)

    def _replace(
        self,
        node: nodes.Element,
        path: str,
        anchor: str | None,
        *,
        download: bool = False,
    ) -> None:
        docname = self._page(node, path)
        explicit = node.get("refexplicit", False)
        if docname is None:
            source = node.source or self.env.doc2path(self.env.docname)
            file = os.path.normpath(os.path.join(os.path.dirname(source), path))
            if download and os.path.isfile(file):  # the file itself, as a download
                ref = addnodes.download_reference(
                    refdomain=None,
                    reftype="myst",
                    refdoc=self.env.docname,
                    refexplicit=explicit,
                    reftarget="/" + os.path.relpath(file, str(self.env.srcdir)),
                )
                ref.extend(child.deepcopy() for child in node.children)
                ref.source, ref.line = node.source, node.line
                node.replace_self(ref)
            return
        ref = _doc_reference(
            docname=docname,
            anchor=anchor,
            refdoc=self.env.docname,
            text=node.astext() if explicit else None,
        )
        if explicit:  # keep the link text's markup
            ref[0].children = []
            ref[0].extend(child.deepcopy() for child in node[0].children)
        ref.source, ref.line = node.source, node.line
        node.replace_self(ref)


class CliHelp(SphinxDirective):
    """``.. cli-help::``: ``torchrl-bier --help`` and each command's ``--help``."""

    has_content = False

    def run(self):
        from torchrl_bier.cli import build_parser

        saved = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = "92"  # argparse wraps at the terminal's width
        try:
            parser = build_parser()
            (sub,) = [
                a for a in parser._actions if isinstance(a, argparse._SubParsersAction)
            ]
            texts = [("torchrl-bier --help", parser.format_help())]
            texts += [
                (f"torchrl-bier {name} --help", command.format_help())
                for name, command in sub.choices.items()
            ]
        finally:
            if saved is None:
                os.environ.pop("COLUMNS", None)
            else:
                os.environ["COLUMNS"] = saved
        out = []
        for title, text in texts:
            out.append(nodes.rubric(title, "", nodes.literal(title, title)))
            out.append(nodes.literal_block(text, text, language="text"))
        return out


def setup(app):
    app.add_config_value("site_repository_pages", {}, "env", types=[dict])
    app.add_role("guide", GuideRole())
    app.add_transform(RepositoryLinks)
    app.add_directive("cli-help", CliHelp)
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}
