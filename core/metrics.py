"""Episode metrics: named, parameterised functions of an :class:`EpisodeRecord`.

Plugins register :class:`Metric` subclasses with ``registry.add``; a study file selects them
by name in its ``metrics`` list. Metrics that every episode should get regardless of the
study come from the ``hristudy_episode_metrics`` hook instead.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .params import Parameterised

if TYPE_CHECKING:
    from .record import EpisodeRecord

__all__ = ["Metric"]


class Metric(Parameterised, ABC):
    """A metric of one episode.

    Subclasses set ``name`` and ``doc``, optionally ``Params``, and implement
    :meth:`compute`. Column names are the keys of the returned mapping; a metric with one
    value returns ``{self.name: value}``.
    """

    kind: ClassVar[str] = "metric"
    doc: ClassVar[str] = ""

    @abstractmethod
    def compute(self, record: EpisodeRecord) -> Mapping[str, float]:
        """Return the metric's column values for the episode (NaN when undefined)."""

    def series(self, record: EpisodeRecord) -> Mapping[str, np.ndarray]:
        """Optional per-step series (same length as ``record.t``) stored with the episode."""
        return {}
