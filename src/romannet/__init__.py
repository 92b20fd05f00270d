"""romannet: PAC-RoManNet (Kumra, Joshi, Sahin, ICRA 2022) in a headless PyBullet workbench."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("romannet")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"
