"""The package version, in one place (read by the CLI, results and certificates): the installed
distribution's metadata, whose number is ``pyproject.toml``'s; a source checkout that was never
installed reads that file itself."""

from importlib.metadata import PackageNotFoundError, version


def _version() -> str:
    try:
        return version("rexfs")
    except PackageNotFoundError:  # run from a source checkout without `pip install`
        import re
        from pathlib import Path

        text = (Path(__file__).resolve().parent.parent / "pyproject.toml").read_text()
        return re.search(r'^version\s*=\s*"([^"]+)"', text, re.M).group(1)


__version__ = _version()
