"""Ship a search result: certificate, generated module and report, as one set.

:func:`write_outputs` is what ``sosccm synth`` does after the search, as a
library function for scripts and notebooks: it re-checks the certificate as
it will be written (adding the verification block changes its hash), saves
it, generates the numpy module, imports it and writes the report with its
plots. The whole set is written into a fresh hidden directory next to the
target and moved into place in one step, so a reader never sees the
certificate of one run beside the report of another, and a run that fails or
is killed leaves the previous set (or nothing) behind, never half a set.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sosccm._files import atomic_write_text
from sosccm.certificate import from_document, save_certificate
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.errors import SOSCCMError
from sosccm.report import write_report
from sosccm.verify import check

__all__ = ["Outputs", "OutputDirectoryError", "write_outputs", "replace_directory", "MANIFEST"]

#: The file that marks a directory as an sosccm output set (and lists it).
MANIFEST = "sosccm-outputs.json"


class OutputDirectoryError(SOSCCMError, ValueError):
    """The output directory cannot hold an output set (not ours, not writable, ...)."""


@dataclass
class Outputs:
    """The files of one output set.

    Attributes
    ----------
    directory : Path
    certificate, module, report : Path or None
        ``<name>.cert.json``, ``<name>_metric.py``, ``<name>_report.md``.
    plots : list of Path
    verification : VerificationReport or None
        The proof of the certificate exactly as written (None if unverified).
    certificate_sha256 : str
    """

    directory: Path
    certificate: Path | None = None
    module: Path | None = None
    report: Path | None = None
    plots: list[Path] = field(default_factory=list)
    verification: Any | None = None
    certificate_sha256: str = ""

    def files(self) -> list[Path]:
        """Every file of the set, the certificate first."""
        return [p for p in (self.certificate, self.module, *self.plots, self.report) if p]


def write_outputs(
    result: Any,
    directory: str | os.PathLike[str],
    *,
    simulation: Any | None = None,
    unverified: bool = False,
    progress: Callable[[str], None] | None = None,
    units: dict[str, str] | None = None,
) -> Outputs:
    """Write the certificate, the generated module and the report of a result.

    Parameters
    ----------
    result : CCMResult
        A verified result (or, with `unverified`, any result with a metric).
    directory : path-like
        The output directory: created if missing; if it exists it must be
        empty or hold an earlier output set (its manifest), which is replaced.
    simulation : SimulationSpec, optional
        Initial states and horizon for the report's closed-loop plots.
    unverified : bool
        Write the files of a metric the verifier did not prove, labelled so
        (certificate ``verification`` null, module ``VERIFIED = False``).
    progress : callable, optional
        Called with one line per phase.
    units : dict of str to str, optional
        Units for the report's axis labels, by state or input name and
        ``"t"`` (``SystemSpec.units``).

    Returns
    -------
    Outputs
        With ``verification`` None when nothing was proved. When the
        certificate as written cannot be re-proved, nothing is written and
        the returned set is empty (``files()`` is ``[]``).

    Raises
    ------
    OutputDirectoryError
        If `directory` is empty text, a file, not writable, or a non-empty
        directory that is not an output set.
    """
    say = progress or (lambda _: None)
    target = _target(directory)
    if result.certificate is None or result.W is None:
        raise ValueError("write_outputs: the result has no metric to write")
    if not (result.verified or unverified):
        raise ValueError("write_outputs: the result is not verified (pass unverified=True)")
    cert = result.certificate
    report = None
    block = None
    if result.verified:
        block = {"proved": True, "checked_sha256": result.verification.certificate_sha256}
    doc = dataclasses.replace(cert, verification=block).to_dict(with_sha256=True)
    if result.verified:
        # The verification block changes the hash: what is shipped is checked
        # once more, so that VERIFIED in the module refers to this very file.
        say("re-checking the certificate as written")
        report = check(doc)
        if not report.proved:
            return Outputs(directory=target)
    shipped = from_document(doc)
    build = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        out = _write_set(build, shipped, result, report, simulation, say, units)
        replace_directory(build, target)
    except BaseException:
        shutil.rmtree(build, ignore_errors=True)
        raise
    return _moved(out, build, target)


def _target(directory: str | os.PathLike[str]) -> Path:
    if not os.fspath(directory):
        raise OutputDirectoryError("the output directory is empty text; name a directory")
    target = Path(directory).absolute()
    where = f"{os.fspath(directory)}: output directory"
    if target.exists() and not target.is_dir():
        raise OutputDirectoryError(f"{where}: exists and is not a directory")
    if target.is_dir() and any(target.iterdir()) and not (target / MANIFEST).is_file():
        raise OutputDirectoryError(
            f"{where}: not empty and not an earlier output set (no {MANIFEST}); "
            "choose a new or empty directory"
        )
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputDirectoryError(f"{where}: cannot create it: {exc.strerror or exc}") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputDirectoryError(f"{where}: its parent directory is not writable")
    return target


def _write_set(
    build: Path, cert: Any, result: Any, report: Any, simulation: Any, say, units=None
) -> Outputs:
    name = result.system.name
    out = Outputs(directory=build, verification=report)
    out.certificate = build / f"{name}.cert.json"
    out.certificate_sha256 = save_certificate(cert, out.certificate)
    out.module = write_metric_module(cert, build, report)
    say("writing the report and plots")
    metric = load_metric_module(out.module)
    names = [out.certificate.name, out.module.name]
    written = write_report(build, result, metric, report, simulation, files=names, units=units)
    out.plots, out.report = written[:-1], written[-1]
    manifest = {
        "certificate_sha256": out.certificate_sha256,
        "verified": report is not None,
        "files": [p.name for p in out.files()],
    }
    # Written last: a directory with a manifest holds a complete set.
    atomic_write_text(build / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    os.chmod(build, 0o755)
    return out


def replace_directory(build: Path, target: Path) -> None:
    """Move the finished directory `build` to `target`; the old one (if any) is moved aside first.

    A directory cannot be replaced in one ``os.replace`` when the target
    exists, so the window in which `target` is missing is two renames long,
    and it is never half-filled.
    """
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old.{os.getpid()}")
        os.replace(target, old)
    os.replace(build, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _moved(out: Outputs, build: Path, target: Path) -> Outputs:
    def move(p: Path | None) -> Path | None:
        return None if p is None else target / p.relative_to(build)

    return dataclasses.replace(
        out,
        directory=target,
        certificate=move(out.certificate),
        module=move(out.module),
        report=move(out.report),
        plots=[move(p) for p in out.plots],
    )
