"""Design of the model-based learning filter: L = γ·Ĉ⁻¹ and Q chosen by the convergence
certificate of :mod:`auvctl.frequency` (the same certificate, the same verdict ``holds``)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .. import _deprecations, measured
from .. import controllers as ctrl_mod
from .. import frequency as freq
from ..conventions import OMEGA_DIST, PATH_AXES, TRIMS
from ..scenarios import Scenario
from .filters import QFilter, inverse_filter
from .model import ModelILC
from .surrogate import belief_linearization, nominal_response

__all__ = ["Design", "design", "KIND"]

KIND = "auvctl.design"      # design.json's "kind" (RunSpec.ilc_design reads such files)


@dataclass(frozen=True)
class Design:
    """A learning filter L (per axis, dynamic: γ·Ĉ⁻¹) and Q, with its certificate.

    ``certificate`` (:class:`auvctl.frequency.Certificate`): the sufficient bound
    |Q|·|1 − (C L)_ii| per axis and σ̄(Q(I − C L)) coupled over trims, the candidate plants
    of the uncertainty set around the belief and ω; it holds when sup < 1 − ``margin``.
    ``predicted``: the contraction of the first learning trial at ω0, |1 − Q(ω0)·(C L)_ii(ω0)|
    per axis, for the belief's own loop; ``asymptotic``: Q·|1 − (C L)_ii| per trial. Only
    the belief and the declared disturbance model are read, never the scenario's true plant
    or disturbance phases.
    """

    scenario: str
    base: str
    gain: float
    cutoff_hz: float
    order: int
    margin: float
    certificate: freq.Certificate
    predicted: dict
    asymptotic: dict = field(default_factory=dict)
    candidates: list = field(default_factory=list)
    seconds: float = 0.0
    model_error: dict | None = None      # measured on recorded trials (ModelError.to_dict())

    @property
    def entries(self) -> list:
        return self.certificate.entries

    @property
    def sup(self) -> float:
        return self.certificate.sup

    @property
    def holds(self) -> bool:
        """The certificate's verdict: sup < 1 − margin."""
        return self.certificate.holds

    @property
    def certified(self) -> bool:
        """Deprecated name of :attr:`holds` (0.2); removed in 0.5.0."""
        _deprecations.warn_name("Design.certified")
        return self.holds

    def __repr__(self) -> str:
        p = max(self.predicted.values()) if self.predicted else float("nan")
        return (f"Design(L = {self.gain:g}·Ĉ⁻¹, Q order {self.order} {self.cutoff_hz:g} Hz, "
                f"base {self.base}, {self.scenario}: certificate "
                f"{'holds' if self.holds else 'DOES NOT HOLD'} (sup {self.sup:.4f}, required "
                f"< {1 - self.margin:g}), predicted contraction {p:.4f}, "
                f"{len(self.candidates)} candidates; .format(), .to_dict(), .config())")

    def config(self, virtual: int = 2) -> ModelILC:
        return ModelILC(gain=self.gain, cutoff_hz=self.cutoff_hz, order=self.order,
                        virtual=virtual)

    def plot(self, kind: str = "ilc_certificate_bound", **kw):
        """Draw the design's certificate (:meth:`auvctl.frequency.Certificate.plot`)."""
        return self.certificate.plot(kind, **kw)

    def to_dict(self) -> dict:
        """JSON-ready; ``auvctl ilc-design --out`` writes it as design.json, which
        ``auvctl simulate --ilc-design`` reads (``kind`` and ``law`` say what it is)."""
        return {"kind": KIND, "law": ModelILC.name,
                "scenario": self.scenario, "base": self.base, "L": f"{self.gain:g}·Ĉ⁻¹(jω)",
                "gain": self.gain, "cutoff_hz": self.cutoff_hz, "order": self.order,
                "margin": self.margin, "sup": self.sup, "holds": self.holds,
                "entries": self.entries, "predicted": self.predicted,
                "asymptotic": self.asymptotic, "candidates": self.candidates,
                "seconds": self.seconds, "model_error": self.model_error,
                "sup_model": self.certificate.sup_model,
                "sup_data": self.certificate.sup_data,
                "certificate": self.certificate.to_dict()}

    def format(self) -> str:
        lines = [f"Model-based ILC design — {self.scenario}, base {self.base}",
                 f"L(jω) = {self.gain:g}·Ĉ(jω)⁻¹ (3×3, belief loop linearised at the trims "
                 f"{', '.join(TRIMS)}, mean), within Q's band; 0 where Q < 1e-4",
                 self.certificate.format()]
        p = self.predicted
        lines.append("predicted contraction at 0.3 rad/s, trial 1 / trial 0: " + ", ".join(
            f"{a} {p[a]:.4f}" for a in PATH_AXES))
        if self.asymptotic:
            lines.append("  per trial once learned, Q·|1 − (LC)_ii|: " + ", ".join(
                f"{a} {self.asymptotic[a]:.4f}" for a in PATH_AXES))
        c = self.certificate
        lines.append(f"bound without the model error {c.sup_model:.4f}" + (
            "; the model error is not covered (no recorded trials: --data)"
            if c.sup_data is None else f", with the measured model error {c.sup_data:.4f}"))
        lines.append(f"design ({len(self.candidates)} candidates) in {self.seconds:.1f} s")
        return "\n".join(lines)


def design(scenario: Scenario | None = None, base: str = "diarc", margin: float = 0.1,
           gains=(0.5, 0.75, 1.0), cutoffs_hz=(0.1, 0.15), orders=(2,),
           n_random: int = 3, trims=TRIMS, data=None, workers: int = 1) -> Design:
    """Choose L = γ·Ĉ⁻¹ and Q (cutoff, order) minimising the predicted contraction at ω0
    (the largest axis) subject to the certificate sup < 1 − ``margin`` over the uncertainty
    set around the belief (:func:`auvctl.frequency.responses`,
    :func:`auvctl.frequency.certificate`).

    The predicted contraction is that of the first learning trial at the disturbance line,
    |ê_1|/|ê_0| = |1 − Q(ω0)·(C L)_ii(ω0)| (the trial recursion e_1 = Q(I − C L)e_0 +
    (1 − Q)e_0); ``asymptotic`` is the per-trial factor Q·|1 − (C L)_ii| once the (1 − Q)
    part is all that is left. Default cutoffs stop at 0.15 Hz: above it the serial law's
    measured noise floor grows (:class:`auvctl.learning.SerialILC` notes), which the
    certificate does not see.

    ``data``: recorded learning trials on ``base`` (:class:`auvctl.measured.Record` or
    a measured :class:`auvctl.measured.ModelError`): every candidate's certificate then
    carries the measured model error (:func:`auvctl.frequency.certificate`), and the design
    records it with the measured per-trial contraction. ``workers``: processes for the
    linearisations (:func:`auvctl.frequency.responses`).

    Default: the paper's helical dive with Disturbance 1, base DIARC.
    """
    from .driver import belief_scenario
    t0 = time.perf_counter()
    sc = scenario or Scenario.paper("helical", disturbance=1)
    lins = belief_linearization(belief_scenario(sc), base)
    resp = freq.responses(sc, (base,), trims, n_random, workers=workers)
    name = ctrl_mod.make(base).name
    if isinstance(data, measured.Record):
        data = freq.measure(resp, data)
    om = resp[(name, trims[0])]["omega"]
    Ch = nominal_response(lins, om)
    i0 = int(np.argmin(np.abs(om - OMEGA_DIST)))
    cands, best = [], None
    for order in orders:
        for fc in cutoffs_hz:
            q = QFilter(fc, order).response(om / (2 * np.pi), sc.dt)
            for g in gains:
                L = inverse_filter(Ch, g)
                cert = freq.certificate(resp, L, fc, order, sc, learning_filter=f"{g:g}·Ĉ⁻¹(jω)",
                                        required=1.0 - margin, data=data)
                # prediction: the belief's own loop (first draw "exact": plant = belief)
                Cs = resp[(name, "helix" if "helix" in trims else trims[0])]["C"][0, i0]
                LC = np.diag(Cs @ L[i0])                      # (C L)_ii: error recursion
                pred = np.abs(1 - q[i0] * LC)                 # trial 1 / trial 0 at ω0
                asym = q[i0] * np.abs(1 - LC)                 # per trial, once learned
                c = {"gain": g, "cutoff_hz": fc, "order": order, "sup": cert.sup,
                     "predicted_max": float(pred.max()), "certificate": cert,
                     "predicted": dict(zip(PATH_AXES, pred.tolist(), strict=True)),
                     "asymptotic": dict(zip(PATH_AXES, asym.tolist(), strict=True))}
                cands.append(c)
                if cert.holds and (best is None or c["predicted_max"] < best["predicted_max"]):
                    best = c
    chosen = best or min(cands, key=lambda c: c["sup"])
    return Design(scenario=sc.name, base=name, gain=chosen["gain"], cutoff_hz=chosen["cutoff_hz"],
                  order=chosen["order"], margin=margin, certificate=chosen["certificate"],
                  predicted=chosen["predicted"], asymptotic=chosen["asymptotic"],
                  candidates=[{k: v for k, v in c.items() if k != "certificate"} for c in cands],
                  seconds=time.perf_counter() - t0,
                  model_error=data.to_dict() if data is not None else None)
