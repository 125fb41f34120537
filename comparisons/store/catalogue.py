"""What each stored estimator is, read from the results alone: label, name, family tag, parameters.

A report never imports an estimator to learn what it is (a results directory
someone sent you may name a plug-in module; importing it would run its code).
The sweep stores each estimator's tags (``family``: ``particle``, ``gaussian``
or ``other``), its canonical spec (every parameter, defaults filled in) and its
given parameters in ``sweep.json`` and in every trial's metadata; the trial
table carries the family as ``estimator_family``. :func:`catalogue` reads them
back.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from filter_zoo.estimators.tags import MULTIMODAL_REPRESENTATIONS

#: A parameter boundary inside a spec's brackets: a comma followed by ``name=``.
_PARAMETER_START = re.compile(r",(?=[A-Za-z_]\w*=)")


@dataclass(frozen=True)
class StoredEstimator:
    """One estimator as the results directory describes it.

    Attributes
    ----------
    label : str
        The label its results are filed under.
    name : str
        Registry name or ``module:Class``.
    family : {"particle", "gaussian", "other"}
        Its ``family`` tag, as stored at sweep time.
    spec : str
        The canonical spec (every parameter, defaults filled in).
    params : dict
        Every parameter as it ran (parsed from ``spec``).
    non_default : dict
        The parameters that differ from the estimator's defaults (those in its label).
    tags : dict
        All stored tags.
    """

    label: str
    name: str
    family: str
    spec: str
    params: dict[str, Any] = field(default_factory=dict)
    non_default: dict[str, Any] = field(default_factory=dict)
    tags: dict[str, Any] = field(default_factory=dict)

    @property
    def multimodal(self) -> bool:
        """Whether its belief can hold several modes, by its stored ``representation`` tag (particles, a mixture, a grid).

        A store written before that tag existed: whether it is of the particle family.
        """
        representation = self.tags.get("representation")
        if representation is None:
            return self.family == "particle"
        return representation in MULTIMODAL_REPRESENTATIONS

    @property
    def truncates(self) -> bool:
        """Whether a Gaussian filter truncates its belief to the free space (its ``truncate`` parameter)."""
        return self.family == "gaussian" and bool(self.params.get("truncate", True))


def spec_params(spec: str) -> dict[str, Any]:
    """The parameters of a canonical spec ``name[key=value,...]`` (values as Python literals, else strings)."""
    if not spec.endswith("]") or "[" not in spec:
        return {}
    inner = spec[spec.index("[") + 1 : -1]
    params: dict[str, Any] = {}
    for item in _PARAMETER_START.split(inner):
        key, _, text = item.partition("=")
        try:
            params[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            params[key] = text
    return params


def catalogue(config: Mapping[str, Any], summary: pd.DataFrame) -> dict[str, StoredEstimator]:
    """Every estimator label of the trial table, described from ``sweep.json`` and the trial metadata.

    Parameters
    ----------
    config : mapping
        ``sweep.json`` (:meth:`~filter_zoo.comparisons.store.ResultsStore.config`).
    summary : pandas.DataFrame
        The trial table (``estimator``, ``estimator_name``, ``estimator_spec``, ``estimator_family``).
    """
    records = config.get("estimators", {})
    out: dict[str, StoredEstimator] = {}
    columns = [c for c in ("estimator_name", "estimator_spec", "estimator_family") if c in summary]
    firsts = summary.groupby("estimator")[columns].first() if len(summary) else pd.DataFrame()
    for label in dict.fromkeys(summary.get("estimator", pd.Series(dtype=str))):
        record = records.get(label, {})
        stored = firsts.loc[label] if label in firsts.index else pd.Series(dtype=object)
        name = str(record.get("name") or stored.get("estimator_name", label))
        spec = str(record.get("spec") or stored.get("estimator_spec", label))
        tags = dict(record.get("tags") or {})
        family = str(stored.get("estimator_family", tags.get("family", "other")) or "other")
        params = spec_params(spec) or dict(record.get("params", {}))
        label_params = spec_params(label)
        non_default = {key: params.get(key, value) for key, value in label_params.items()}
        out[label] = StoredEstimator(label, name, family, spec, params, non_default, tags)
    return out
