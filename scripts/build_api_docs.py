"""Build the API reference (HTML) from the numpydoc docstrings with pdoc; CI runs it to check that it builds.

    python3 scripts/build_api_docs.py [OUT_DIR]      # default: build/api

Documents the library a user imports: ``motionviewer.core`` with every sub-module (the readers and
writers in ``core/io`` included), ``motionviewer.sources``, ``motionviewer.batch``, the parameter
table ``motionviewer.params`` and the Qt-free viewer model ``motionviewer.viewer``. Warnings
(a docstring pdoc cannot render, a module that does not import) are errors, so the check means
something. It takes about 5 s.
"""

from __future__ import annotations

import pkgutil
import sys
import warnings
from pathlib import Path


def modules() -> list:
    """pdoc adds a package's sub-modules itself, except where the package's ``__all__`` leaves them
    out: ``core.io``'s are named here."""
    import motionviewer.core.io

    names = ["motionviewer.core", "motionviewer.sources", "motionviewer.batch", "motionviewer.params",
             "motionviewer.viewer"]
    for info in pkgutil.iter_modules(motionviewer.core.io.__path__, "motionviewer.core.io."):
        if not info.name.rsplit(".", 1)[-1].startswith("_"):
            names.append(info.name)
    return names


def main(out="build/api") -> int:
    import pdoc
    import pdoc.render

    warnings.simplefilter("error")
    pdoc.render.configure(docformat="numpy", footer_text="motionviewer API reference")
    pdoc.pdoc(*modules(), output_directory=Path(out))
    n = len(list(Path(out).rglob("*.html")))
    print(f"API reference: {n} pages in {out}")
    return 0 if n > 10 else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
