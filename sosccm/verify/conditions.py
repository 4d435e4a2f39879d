"""The exact matrices of every condition of a certificate (form, bounds, extensions)."""

from __future__ import annotations

from sosccm.certificate.forms import form
from sosccm.certificate.model import Certificate
from sosccm.verify.extensions import exact_extension
from sosccm.verify.forms import exact_form
from sosccm.verify.matrices import MetricParts, PolyMatrix, added, negated

__all__ = ["condition_matrices"]


def condition_matrices(cert: Certificate) -> dict[str, PolyMatrix]:
    """``P(x)`` of every condition of the certificate, exactly, in user coordinates.

    The form's main condition from its verifier (plus each extension's
    :meth:`~sosccm.verify.extensions.base.ExactExtension.form_term`);
    ``metric_lower``: ``W``;
    ``metric_upper``: ``-W``; each extension's conditions from its verifier.
    """
    parts = MetricParts.of(cert)
    main = exact_form(cert.form).matrix(cert, parts)
    for name in cert.extensions:
        term = exact_extension(name).form_term(cert, parts)
        if term is not None:
            main = added(main, term)
    out = {
        form(cert.form).condition: main,
        "metric_lower": parts.W,
        "metric_upper": negated(parts.W),
    }
    for name in cert.extensions:
        out.update(exact_extension(name).matrices(cert, parts))
    return out
