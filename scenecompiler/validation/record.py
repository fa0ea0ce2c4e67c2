"""The validation record: one typed, JSON-able result for every validation.

One scene or many, in-process or on a Dask worker, a validation ends in one
:class:`ValidationRecord`; the CLI, ``report.json``, ``report.html``,
``results.jsonl`` and sweeps all read that record and nothing else.

Statuses (docs/model.md §5):

==============  ===========================================================================
``PASS``        the render agrees with the reference under the pass rule, and everything that
                lights the image is in the reference
``FAIL``        the render disagrees with the reference (exit status 1)
``INCOMPLETE``  the compared part agrees, but something that lights the image (a light, an
                emissive surface, an environment, an IES profile) is not in the reference:
                ``left_out`` names it (exit status 1; 0 with ``--allow-incomplete``)
``ERROR``       the scene could not be validated: bad input (``error_type`` ``SceneError``,
                exit status 2) or a job that failed to run (exit status 3)
==============  ===========================================================================
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

from ..util.errors import EXIT_BAD_INPUT, EXIT_FAIL, EXIT_INTERNAL, EXIT_OK
from ..util.jsonio import plain

__all__ = ["ValidationRecord", "STATUSES", "PASS", "FAIL", "INCOMPLETE", "ERROR", "status_of", "exit_status"]

PASS, FAIL, INCOMPLETE, ERROR = "PASS", "FAIL", "INCOMPLETE", "ERROR"
STATUSES = (PASS, FAIL, INCOMPLETE, ERROR)



def status_of(agrees: bool, left_out: Sequence[str]) -> str:
    """FAIL where the comparison fails; else INCOMPLETE when something was left out; else PASS."""
    if not agrees:
        return FAIL
    return INCOMPLETE if left_out else PASS


@dataclass(frozen=True)
class ValidationRecord:
    """What one validation found (the fields of ``report.json``'s ``scenes`` entries).

    name, scene: the scene's label and absolute path; status: one of :data:`STATUSES`;
    mode, variant, integrator, spp, tol, width, height: what was rendered and the tolerance;
    criterion: the pass rule applied, in words; primary: the comparison the status rests on
    ('aov' or 'analytic'); metrics: comparison name -> metric name -> value
    (:class:`scenecompiler.validation.compare.Metrics`); reference_kind: the primary reference;
    timings: stage -> seconds; features: the model features the scene uses; notes: what was
    ignored or approximated; left_out: what lights the image but is not in the reference;
    global_metrics: ``--global``'s numbers; term_metrics: with ``--terms``, part -> metrics of that part
    of the render against the same part of the reference (docs/model.md §9; ``metrics`` stays the
    total's); arbiter: the arbiter's verdict on a physical validation (docs/arbiter.md:
    ``ArbiterResult.to_dict``), None where it did not run; images: kind -> file path relative to the report
    directory; overrides, options: the job's session-layer overrides and validate options;
    key: the job key; error, error_type: why an ERROR record has no numbers; worker,
    job_seconds, finished_at: where and how long the job ran.
    """

    name: str
    scene: str
    status: str
    mode: str = ""
    variant: str = ""
    integrator: str = ""
    spp: int = 0
    tol: float = 0.0
    width: int = 0
    height: int = 0
    criterion: str = ""
    primary: str = ""
    metrics: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    reference_kind: str = ""
    timings: Mapping[str, float] = field(default_factory=dict)
    features: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    left_out: tuple[str, ...] = ()
    global_metrics: Optional[Mapping[str, Any]] = None
    term_metrics: Optional[Mapping[str, Mapping[str, Any]]] = None
    arbiter: Optional[Mapping[str, Any]] = None
    images: Mapping[str, Any] = field(default_factory=dict)
    overrides: tuple = ()
    options: Mapping[str, Any] = field(default_factory=dict)
    key: str = ""
    error: Optional[str] = None
    error_type: Optional[str] = None
    worker: Optional[str] = None
    job_seconds: Optional[float] = None
    finished_at: Optional[float] = None

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {', '.join(STATUSES)}, got {self.status!r}")

    @property
    def passed(self) -> bool:
        """True only for PASS (an INCOMPLETE validation did not check everything)."""
        return self.status == PASS

    @property
    def scene_path(self) -> str:
        return self.scene

    @property
    def primary_metrics(self) -> Mapping[str, Any]:
        return self.metrics.get(self.primary, {}) if self.primary else {}

    def replace(self, **changes: Any) -> "ValidationRecord":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values; ``passed`` is included for readers of the JSON."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["passed"] = self.passed
        return plain(d)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ValidationRecord":
        """The record :meth:`to_dict` wrote (unknown keys are ignored; sequences become tuples)."""
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        for k in ("features", "notes", "left_out"):
            if k in kw:
                kw[k] = tuple(kw[k] or ())
        if "overrides" in kw:
            kw["overrides"] = tuple(tuple(o) for o in kw["overrides"] or ())
        if "status" not in kw:  # a record written before statuses existed
            kw["status"] = ERROR if d.get("error") else (PASS if d.get("passed") else FAIL)
        return cls(**kw)

    @classmethod
    def for_error(cls, name: str, scene: str, error: str, error_type: str, **kw: Any) -> "ValidationRecord":
        return cls(name=name, scene=scene, status=ERROR, error=error, error_type=error_type, **kw)


def exit_status(records: Sequence[ValidationRecord], *, allow_incomplete: bool = False) -> int:
    """0 when every record is PASS (or INCOMPLETE with ``allow_incomplete``); 1 for FAIL or INCOMPLETE;
    2 when an input was bad; 3 when a job failed to run for another reason. The worst wins."""
    code = EXIT_OK
    for r in records:
        if r.status == ERROR:
            code = max(code, EXIT_BAD_INPUT if r.error_type == "SceneError" else EXIT_INTERNAL)
        elif r.status == FAIL or (r.status == INCOMPLETE and not allow_incomplete):
            code = max(code, EXIT_FAIL)
    return code
