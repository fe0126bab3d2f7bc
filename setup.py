"""Only what ``pyproject.toml`` cannot say: the case templates ship inside the package.

``case_templates/`` stays at the top of the repository (it is what a user reads and edits)
and is installed as the package ``dpmval._templates`` (its scene folders as namespace
packages, as are data folders such as ``dpmval/report/templates``, so setuptools knows
they are meant to ship); pyproject's ``packages.find`` cannot list a package whose folder
lies outside ``dpmval/``.
"""

from setuptools import find_namespace_packages, setup

TEMPLATES = "case_templates"
NOT_PACKAGES = ["__pycache__", "*.__pycache__"]

setup(
    packages=[*find_namespace_packages(include=["dpmval", "dpmval.*"], exclude=NOT_PACKAGES),
              "dpmval._templates",
              *(f"dpmval._templates.{p}"
                for p in find_namespace_packages(where=TEMPLATES, exclude=NOT_PACKAGES))],
    package_dir={"dpmval._templates": TEMPLATES},
)
