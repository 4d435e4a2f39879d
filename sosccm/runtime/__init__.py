"""Runtime CCM tracking controller and open-loop path images (numpy only).

This package is self-contained: it imports nothing from the rest of sosccm,
so ``sosccm/runtime`` can be copied next to a generated metric module into
another project.
"""

from ._checks import unsupported_mode
from .controller import CCMController, ControlDiagnostics, OutsideDomainWarning
from .geodesic import GeodesicError, GeodesicResult, GeodesicSolver
from .path_image import PathImageError, PathImageResult, path_image_control
from .simulate import Reference, TrackingResult, generate_reference, simulate_tracking

__all__ = [
    "CCMController",
    "ControlDiagnostics",
    "OutsideDomainWarning",
    "GeodesicError",
    "GeodesicResult",
    "GeodesicSolver",
    "PathImageError",
    "PathImageResult",
    "Reference",
    "TrackingResult",
    "generate_reference",
    "path_image_control",
    "simulate_tracking",
    "unsupported_mode",
]
