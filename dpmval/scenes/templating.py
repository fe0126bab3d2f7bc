"""The Jinja side of rendering a case: one environment per template folder, its compiled
templates kept beside the result cache.

Imported only when a template is rendered (:func:`dpmval.scenes.base.render_tree` on a
miss of the kept rendered files, :mod:`dpmval.scenes.rendered`): importing Jinja costs a
one-impact run ~25 ms of CPU.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jinja2

from dpmval.cache import default_cache_dir

# how the templates are compiled (besides StrictUndefined and the loader)
JINJA_OPTIONS: dict[str, Any] = {"keep_trailing_newline": True, "trim_blocks": True,
                                 "lstrip_blocks": True, "autoescape": False}


@functools.cache
def make_environment(template_dir: Path, include_dir: Path,
                     foam: Callable[[Any], str]) -> jinja2.Environment:
    """One Jinja environment per template folder (``include_dir``: the shared includes;
    ``foam``: the ``foam`` filter): compiled templates are reused across cases (a
    37-case suite otherwise spends most of a warm run recompiling them); Jinja still
    checks modification times, so edited templates are picked up. Across processes the
    compiled code is kept beside the result cache (Jinja's bytecode cache, keyed by the
    template's name and checked against its source's checksum): compiling a scene's
    templates costs a one-impact run ~40 ms of its ~0.5 s."""
    env = jinja2.Environment(
        bytecode_cache=KeptBytecode(_bytecode_dir()),
        # scene templates first, then shared includes ({% include "foam_header.j2" %})
        loader=jinja2.FileSystemLoader([str(template_dir), str(include_dir)]),
        undefined=jinja2.StrictUndefined, **JINJA_OPTIONS)
    env.filters["foam"] = foam
    return env


class KeptBytecode(jinja2.FileSystemBytecodeCache):
    """Jinja's bytecode cache whose folder may vanish or refuse writes (a pruned or
    read-only cache): the compiled code is then not kept, and the render goes on."""

    def load_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            super().load_bytecode(bucket)
        except OSError:  # no folder (or a file in its place): compiled afresh
            pass

    def dump_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            os.makedirs(self.directory, exist_ok=True)
            super().dump_bytecode(bucket)
        except OSError:
            pass


def _bytecode_dir() -> str:
    """The templates' compiled code folder. Jinja checks a template's source and the
    Python version, not the options it was compiled with: they and Jinja's version name
    the folder."""
    made_by = f"{jinja2.__version__}:{sorted(JINJA_OPTIONS.items())}:StrictUndefined"
    digest = hashlib.sha256(made_by.encode()).hexdigest()[:16]
    return str(default_cache_dir() / "templates" / digest)
