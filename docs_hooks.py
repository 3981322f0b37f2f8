"""MkDocs hooks (mkdocs.yml `hooks:`): the site's home page is the README, and equations
are typeset at build time.

- **Home page.** `index.md` is generated from README.md (one text, so the quickstart on
  the site is the one the tests run): links into `docs/` lose their `docs/` prefix, and
  links to other files of the repository (outside the site) become plain text, and
  `<img src="docs/...">` loses the prefix too. `changelog.md` is generated from
  CHANGELOG.md the same way, and a link to CHANGELOG.md points to it.
- **Math.** `pymdownx.arithmatex` (generic mode) marks `$...$` and `$$...$$`; this hook
  converts each to MathML with latex2mathml, which browsers render natively: no
  JavaScript, no CDN, nothing fetched when the site is built or read.
- **Defaults as values.** `CoreDefaults` is a griffe extension (mkdocs.yml, mkdocstrings
  `extensions:`): a signature default written `CORE_DEFAULTS["key"]` (the env's kwargs
  default to the core's config) is shown as the core's value, e.g. `'gains'`, in
  signatures and in `EnvConfig`'s fields; and `DDMRFaultEnv`'s `**overrides` is shown as
  `EnvConfig`'s fields, the keyword parameters the env's runtime signature has.
"""

from __future__ import annotations

import html
import os
import re
from typing import Any

import griffe
from latex2mathml.converter import convert
from mkdocs.structure.files import File, Files

ROOT = os.path.dirname(os.path.abspath(__file__))

_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")


def home_markdown(readme: str) -> str:
    """README.md as the site's index.md."""

    def link(m: "re.Match[str]") -> str:
        bang, text, target = m.groups()
        if re.match(r"[a-z]+://|#|mailto:", target):
            return m.group(0)
        if target.startswith("docs/"):
            return f"{bang}[{text}]({target[len('docs/') :]})"
        if target == "CHANGELOG.md":
            return f"{bang}[{text}](changelog.md)"
        return text  # a file of the repository, not a page of the site

    return _LINK.sub(link, readme).replace('src="docs/', 'src="')


def on_files(files: Files, config: Any) -> Files:
    for source, page in (("README.md", "index.md"), ("CHANGELOG.md", "changelog.md")):
        with open(os.path.join(ROOT, source), encoding="utf-8") as f:
            text = f.read()
        old = files.get_file_from_path(page)
        if old is not None:
            files.remove(old)
        files.append(File.generated(config, page, content=home_markdown(text)))
    return files


_MATH = re.compile(r'<(span|div) class="arithmatex">(.*?)</\1>', re.S)


def _mathml(m: "re.Match[str]") -> str:
    tag, body = m.groups()
    tex = html.unescape(body).strip()
    block = tag == "div"
    for a, b in ((r"\[", r"\]"), (r"\(", r"\)"), ("$$", "$$"), ("$", "$")):
        if tex.startswith(a) and tex.endswith(b):
            tex = tex[len(a) : len(tex) - len(b)].strip()
            break
    out = convert(tex, display="block" if block else "inline")
    return f'<div class="math">{out}</div>' if block else out


def on_page_content(content: str, **kwargs: Any) -> str:
    return _MATH.sub(_mathml, content)


_CORE_DEFAULT = re.compile(r"""^(tuple\()?CORE_DEFAULTS\[['"](\w+)['"]\]\)?$""")


def _core_value(m: "re.Match[str]", defaults: Any) -> str:
    value = defaults[m.group(2)]
    return repr(tuple(value) if m.group(1) else value)


class CoreDefaults(griffe.Extension):
    """Shows ``CORE_DEFAULTS["key"]`` parameter defaults as the core's values."""

    def __init__(self) -> None:
        from ddmr_env import _core

        self.defaults = _core.default_config()

    def on_function_instance(self, *, func: griffe.Function, **kwargs: Any) -> None:
        for p in func.parameters:
            m = _CORE_DEFAULT.match(str(p.default)) if p.default is not None else None
            if m:
                p.default = _core_value(m, self.defaults)
        if func.path == "ddmr_env.env.DDMRFaultEnv.__init__":
            import dataclasses

            from ddmr_env.config import EnvConfig

            params = [p for p in func.parameters if p.kind is not griffe.ParameterKind.var_keyword]
            for f in dataclasses.fields(EnvConfig):
                if f.init:
                    params.append(
                        griffe.Parameter(
                            f.name,
                            annotation=str(f.type),
                            kind=griffe.ParameterKind.keyword_only,
                            default=repr(f.default),
                        )
                    )
            func.parameters = griffe.Parameters(*params)

    def on_attribute_instance(self, *, attr: griffe.Attribute, **kwargs: Any) -> None:
        m = _CORE_DEFAULT.match(str(attr.value)) if attr.value is not None else None
        if m:
            attr.value = _core_value(m, self.defaults)
