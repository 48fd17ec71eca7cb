"""A run's identity: which controller, learning on which base law, after how many trials.

One :class:`Column` names a run everywhere: tables, figures, netCDF coordinates, Monte Carlo
columns and the paper's values. Its rules, defined here once:

* ``key`` (machine name, files and CSV headers): ``"ismc"``, ``"diarc"``; ``"larc-k"`` for
  trial k of a learning controller (``"larc-0"``: its trial 0, the base law alone); any other
  run of iteration k ≥ 1 is ``"<controller>-k"``.
* ``label`` (the paper's spelling): the key in capitals, ``"ISMC"``, ``"DIARC"``, ``"LARC-1"``;
  learning on a base other than DIARC or with a law other than the paper's serial law (the
  paper's LARC is both) says so: ``"LARC-1 (ISMC)"``, ``"LARC-1 (model)"``,
  ``"LARC-1 (ISMC, model)"``.

The learning controllers are those the run specification declares (``RunSpec``'s ``larc``);
a Column only records whether a run was learning (``base``).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Column", "PAPER_BASE", "PAPER_METHOD", "LEARNING"]

PAPER_BASE = "diarc"     # the base law of the paper's LARC
PAPER_METHOD = "serial"  # the learning law of the paper's LARC (Eq. 4)
# The learning controllers (the one declaration; the run specification parses them): name ->
# what it is.
LEARNING = {"larc": "a learning law over trials on the base law (the paper's LARC: serial ILC "
                    "on DIARC)"}


@dataclass(frozen=True)
class Column:
    """One run's identity.

    Attributes
    ----------
    controller : str
        The controller's name (``"ismc"``, ``"diarc"``, ``"larc"``, a user's law).
    iteration : int
        Learning trials done before this run (0: none).
    base : str or None
        The dynamics law learned on, for a learning controller; None otherwise.
    method : str or None
        The learning law's name, for a learning controller (None: the paper's serial law).
    """

    controller: str
    iteration: int = 0
    base: str | None = None
    method: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "controller", str(self.controller).lower())
        object.__setattr__(self, "iteration", int(self.iteration))
        if self.base is not None:
            object.__setattr__(self, "base", str(self.base).lower())
        if self.method == PAPER_METHOD:
            object.__setattr__(self, "method", None)

    @property
    def learns(self) -> bool:
        """A learning controller's trial (any iteration, 0 included)."""
        return self.base is not None

    @property
    def key(self) -> str:
        if self.learns or self.iteration:
            return f"{self.controller}-{self.iteration}"
        return self.controller

    @property
    def paper_like(self) -> bool:
        """Not learning, or learning as the paper's LARC does (serial law on DIARC)."""
        return not self.learns or (self.base == PAPER_BASE and self.method is None)

    @property
    def law(self) -> str | None:
        """The learning law's name, the paper's ``"serial"`` included; None when not
        learning."""
        return (self.method or PAPER_METHOD) if self.learns else None

    @property
    def label(self) -> str:
        text = self.key.upper()
        parts = [self.base.upper()] if self.learns and self.base != PAPER_BASE else []
        if self.learns and self.method is not None:
            parts.append(self.method)
        return text + (f" ({', '.join(parts)})" if parts else "")

    @property
    def tag(self) -> str:
        """A file-name tag: the controller, with ``_it<k>`` for k ≥ 1 (``larc_it1``; trial 0
        of learning is ``larc``, as 0.2 named the files)."""
        return self.controller + (f"_it{self.iteration}" if self.iteration else "")

    @classmethod
    def parse(cls, key: str, learning=tuple(LEARNING), base: str | None = PAPER_BASE,
              method: str | None = None) -> Column:
        """The Column of a ``key``: ``"larc-2"`` → (larc, 2, base, method), ``"diarc"`` →
        (diarc, 0). ``learning`` names the learning controllers; ``base`` and ``method`` are
        theirs."""
        head, sep, tail = str(key).lower().rpartition("-")
        if sep and tail.isdigit():
            learns = head in learning
            return cls(head, int(tail), base if learns else None, method if learns else None)
        return cls(str(key).lower(), 0, None)

    @classmethod
    def of(cls, result) -> Column:
        """The Column of a :class:`~auvctl.simulator.SimResult` (its controller, iteration
        and the learning base recorded in ``info["learning"]``) or of a saved run record
        (a dict with ``controller``, ``iteration`` and optionally ``base``)."""
        if isinstance(result, dict):
            name, base = result["controller"], result.get("base")
            if "base" not in result and str(name).lower() in LEARNING:
                base = PAPER_BASE          # a record of 0.2: its learning ran on DIARC
            return cls(name, int(result.get("iteration", 0)), base, result.get("method"))
        learning = (getattr(result, "info", None) or {}).get("learning") or {}
        base = learning.get("base")
        if base is None and str(result.controller).lower() in LEARNING:
            base = PAPER_BASE              # a learning trial read back from a 0.2 file
        return cls(result.controller, int(getattr(result, "iteration", 0)), base,
                   learning.get("method"))
