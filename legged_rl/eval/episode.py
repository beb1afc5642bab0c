"""How one episode of a rollout went: what scorers score and reports list. Plain Python."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Episode:
    """How one episode went: its end, and each scorer's dict (in the scorers' order)."""

    index: int
    steps: int
    """Control steps simulated."""
    outcome: str
    """"fell", "finished" (the schedule's end reached) or "timeout"."""
    pushes: int
    survival_time_s: float
    exploded: bool = False
    """The simulation went non-finite or unstable (the episode counts as "fell")."""
    scores: list[dict] = field(default_factory=list)

    @property
    def metrics(self) -> dict:
        """Every scorer's metrics in one dict."""
        return {k: v for score in self.scores for k, v in score.items()}
