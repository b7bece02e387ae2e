"""pacerplus: physically simulated pedestrians reconstructed from driving logs."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pacerplus")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+src"
