"""OpenFOAM case templates, one folder per scene (Jinja2 ``*.j2`` and plain files).

This folder stays at the top of the repository; the build maps it into the package as
``dpmval._templates`` (see ``setup.py``), so an installed dpmval finds it through
:mod:`importlib.resources` (:data:`dpmval.scenes.base.TEMPLATE_ROOT`).
"""
