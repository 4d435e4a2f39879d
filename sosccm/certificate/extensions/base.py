"""The extension interface: extra claims a certificate can carry beside its form.

A form (:mod:`sosccm.certificate.forms`) is the main claim. An *extension*
adds claims to it: a disturbance gain and a control bound (tubes), an
explicit feedback law, a forward-invariant region, the remainder of a
polynomial model of non-polynomial dynamics. Its certificate side lives
here, one module per extension: its fields (``extensions.<name>`` in the
file), the SOS conditions it adds (with their sizes and margins), any margin
it adds to the form's own condition, and what the generated module exports
for it. Its exact check lives in :mod:`sosccm.verify.extensions`, its
synthesis in :mod:`sosccm.ccm.extensions`; as for forms, a new extension is
three files.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from fractions import Fraction
from typing import TYPE_CHECKING, Any, ClassVar

from sosccm.errors import CertificateError

if TYPE_CHECKING:  # pragma: no cover - typing only
    from sosccm.certificate.model import Certificate

__all__ = ["Extension", "register", "extension", "extensions"]

_EXTENSIONS: dict[str, Extension] = {}


class Extension(ABC):
    """The certificate side of one extension (subclass, then :func:`register` an instance).

    Attributes
    ----------
    name : str
        The key under ``extensions`` in certificates.
    forms : tuple of str
        The forms it may extend (empty: any).
    """

    name: ClassVar[str]
    forms: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def read(self, data: Mapping[str, Any], cert_shape: tuple[int, int], where: str) -> dict:
        """Read and validate ``extensions.<name>`` (``cert_shape`` is ``(n, m)``)."""

    @abstractmethod
    def write(self, fields: Mapping[str, Any]) -> dict[str, Any]:
        """The JSON of the fields (exact number strings, polynomial objects)."""

    def conditions(self, fields: Mapping[str, Any]) -> tuple[str, ...]:
        """The SOS conditions it adds (given its fields), each required exactly once."""
        return ()

    def rows(self, condition: str, n: int, m: int) -> int:
        """Rows of the matrix of one of its conditions."""
        return n

    def rows_of(self, condition: str, n: int, m: int, fields: Mapping[str, Any]) -> int:
        """Rows of one of its conditions given its fields (default: :meth:`rows`)."""
        return self.rows(condition, n, m)

    def margin(self, condition: str, cert: Certificate) -> Fraction:
        """The margin one of its conditions must carry."""
        raise CertificateError(f"extensions.{self.name}: no condition {condition!r}")

    def extra_margin(self, condition: str, cert: Certificate) -> Fraction:
        """What it adds to the margin of another condition (the form's), default 0."""
        return Fraction(0)

    def controller_modes(self, cert: Certificate) -> tuple[str, ...]:
        """Runtime controller modes it adds to the form's ``CONTROLLER_MODES`` (default none)."""
        return ()

    def module_constants(self, cert: Certificate) -> dict[str, Any]:
        """Constants the generated module exports for it (plain data)."""
        return {}

    def module_source(self, cert: Certificate) -> list[str]:
        """Module-level source lines (functions) the generated module gets for it."""
        return []

    def module_names(self, cert: Certificate) -> tuple[str, ...]:
        """Public names its :meth:`module_source` defines (for ``__all__``)."""
        return ()

    def claim_lines(self, cert: Certificate) -> list[str]:
        """Its claims, for the module docstring."""
        return []


def register(instance: Extension) -> Extension:
    """Register an extension under its name (at the end of its module)."""
    _EXTENSIONS[instance.name] = instance
    return instance


def extension(name: str, where: str = "extensions") -> Extension:
    """The registered extension `name`, or a CertificateError naming the known ones."""
    try:
        return _EXTENSIONS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(_EXTENSIONS)) or "none"
        raise CertificateError(f"{where}.{name}: unknown extension; known: {known}") from None


def extensions() -> dict[str, Extension]:
    """Extension name -> its certificate side."""
    return dict(_EXTENSIONS)
