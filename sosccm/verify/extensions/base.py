"""The verifier side of an extension: exact matrices of its conditions and its checks.

One module per extension (its certificate side is
:mod:`sosccm.certificate.extensions`, its synthesis
:mod:`sosccm.ccm.extensions`). It builds, from the certificate alone and in
exact arithmetic, the matrix ``P(x)`` of each condition it adds (claimed as
``T' (P - margin I) T >= 0`` on the domain) and runs the exact checks only it
needs (for example re-deriving remainder bounds).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from fractions import Fraction
from typing import ClassVar

from sosccm.certificate.model import Certificate
from sosccm.verify.matrices import MetricParts, PolyMatrix
from sosccm.verify.structure import CheckResult, invertible

__all__ = ["ExactExtension", "register", "exact_extension"]

_EXTENSIONS: dict[str, ExactExtension] = {}


class ExactExtension(ABC):
    """The verifier side of one extension (subclass, then :func:`register` an instance)."""

    name: ClassVar[str]

    @abstractmethod
    def matrices(self, cert: Certificate, parts: MetricParts) -> dict[str, PolyMatrix]:
        """Condition name -> its exact ``P(x)`` in user coordinates."""

    def checks(self, cert: Certificate) -> list[CheckResult]:
        """Exact checks of its claims that need no SOS data (default: none)."""
        return []

    def form_term(self, cert: Certificate, parts: MetricParts) -> PolyMatrix | None:
        """An exact matrix it adds to the form's ``P(x)`` (default: none).

        The remainder's rate shift ``s`` adds ``-2 s W``: the polynomial
        condition is then claimed at rate ``lambda + s``.
        """
        return None

    def congruence(
        self, cert: Certificate, condition: str, T: Sequence[Sequence[Fraction]]
    ) -> tuple[bool, str]:
        """Whether T states the claim of `condition` (default: T invertible)."""
        return invertible(T, cert.rows(condition))


def register(instance: ExactExtension) -> ExactExtension:
    """Register an extension's verifier under its name (at the end of its module)."""
    _EXTENSIONS[instance.name] = instance
    return instance


def exact_extension(name: str) -> ExactExtension:
    """The registered verifier of extension `name`."""
    return _EXTENSIONS[name]
