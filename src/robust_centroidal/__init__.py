"""robust_centroidal: robust centroidal momentum trajectories for legged robots.

Nominal and stochastic sequential convex programming (SCP) of the centroidal dynamics, whole-body
DDP with Crocoddyl, PyBullet Monte Carlo trials, and the reports that compare them.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("robust-centroidal")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
