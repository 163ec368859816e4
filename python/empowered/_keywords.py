"""Keyword tables and the docstrings generated from them.

Every public algorithm class has one table: its constructor's own arguments, the fields of
its Rust config (names and defaults read from the Rust config itself at import time,
meanings from the Rust doc comments in :mod:`empowered._config_docs`), and the keywords the
Python layer adds (``minimize`` and the stop criteria). :func:`docstring` renders a table
as the class's numpy-style docstring, and ``tests/test_docstrings.py`` checks, for every
public class, that its docstring names every keyword its constructor accepts.

A new Rust config field needs nothing here: rerun ``scripts/gen_config_docs.py`` and the
field appears with its Rust doc and default. A new class passes its table to
:func:`docstring` in its class body (see ``_search.py``).
"""

import textwrap
from typing import Any, Dict, Iterable, List, NamedTuple, Optional

from ._config_docs import CONFIG_DOCS


class Keyword(NamedTuple):
    """One constructor argument: its name, its default as printed, and what it means."""

    name: str
    default: str
    meaning: str


def _literal(value: Any) -> str:
    if isinstance(value, float) and value != 0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
        return f"{value:g}"
    return repr(value)


def config_keywords(
    struct: str, defaults: Dict[str, Any], overrides: Optional[Dict[str, Keyword]] = None
) -> List[Keyword]:
    """The fields of the Rust config ``struct``, in the Rust order, with the defaults of
    ``defaults`` (a default-constructed object's ``config``); ``overrides`` replaces the
    entries the Python layer resolves itself (such as ``population_size``)."""
    docs = CONFIG_DOCS[struct]
    overrides = overrides or {}
    out = []
    for name in defaults:
        if name in overrides:
            out.append(overrides[name])
            continue
        ty, meaning = docs.get(name, ("", ""))
        nested = _nested_struct(ty)
        default = defaults[name]
        if nested is not None and isinstance(default, dict):
            sub = "; ".join(
                f"``{k}``: {CONFIG_DOCS[nested].get(k, ('', ''))[1].rstrip('.')}"
                for k in default
                if CONFIG_DOCS[nested].get(k, ("", ""))[1]
            )
            if sub:
                meaning = f"{meaning} A dict (a partial one keeps the other defaults) of: {sub}."
        out.append(Keyword(name, _literal(default), meaning or "(see the Rust config)"))
    return out


def _nested_struct(ty: str) -> Optional[str]:
    for name in CONFIG_DOCS:
        if ty == name or ty == f"Option<{name}>":
            return name
    return None


SENSE = Keyword(
    "minimize",
    "False",
    "The sense of the objective. By default rewards are *maximised*, as everywhere in this "
    "package; ``minimize=True`` minimises the values given to ``tell`` (pycma's convention: "
    "pass ``f(x)`` as is). ``result.fbest``, ``ftarget`` and the logs stay in the caller's "
    "units; the update reports (η, μ, weights) are those of the maximised objective.",
)

STOP = [
    Keyword("maxiter", "None", "``stop()`` criterion: the number of completed updates."),
    Keyword("maxfevals", "None", "``stop()`` criterion: the number of evaluated samples."),
    Keyword(
        "ftarget",
        "None",
        "``stop()`` criterion: the best value seen reaches it (≥ when maximising, ≤ when "
        "minimising).",
    ),
    Keyword(
        "tolfun",
        "1e-11",
        "``stop()`` criterion, as pycma's: the range of the last population's values and of "
        "the best values of the last 10 + ⌈30·d/N⌉ iterations is below it.",
    ),
    Keyword(
        "tolx",
        "1e-11",
        "``stop()`` criterion: every standard deviation of the search distribution is below it.",
    ),
]

DIVERSITY_TARGET = Keyword(
    "diversity_target",
    "None",
    "``stop()`` criterion: the Kozachenko–Leonenko entropy (k = 3, nats) of the last "
    "population's outcomes reaches it.",
)

BETA_GUIDANCE = """\
Choosing β: β prices one nat of outcome entropy in reward units, so it scales with the
rewards: multiplying the rewards by 10 needs a 10 times larger β for the same trade-off.
β = 0 is REPS, sample for sample. A useful start is the reward you are willing to give up
for one more nat of outcome entropy; then check the trade-off in the reports and in
``metrics.knn_entropy`` of the outcomes. Measured in this repository (README,
docs/reproductions): on the reaching task, whose final rewards are −10³ to −10⁴, β = 100
and β = 1000 raise the outcome entropy by 14 and 16 nats over REPS and keep ≥ 99 % of its
reward improvement, while β = 10⁴ loses most of it (−13116 against REPS's −1108); on table
tennis, whose rewards are 15–17, β = 1.5 keeps REPS's reward within 5 % and β ≥ 4 spreads
the landings over the whole half at a reward near 2. With a diversity target
instead of a price, ``diversity_target`` stops the run when the outcome entropy reaches it."""


def docstring(
    summary: str,
    positional: Iterable[Keyword],
    keywords: Iterable[Keyword],
    notes: str = "",
) -> str:
    """A numpy-style class docstring: the summary, ``Parameters`` (the positional arguments,
    then every keyword with its default and meaning) and free ``notes``."""
    def wrap(text: str, indent: str) -> List[str]:
        return textwrap.wrap(text, 88, initial_indent=indent, subsequent_indent=indent)

    lines = wrap(summary.strip(), "") + ["", "Parameters", "----------"]
    for k in positional:
        lines.append(f"{k.name} : default {k.default}" if k.default else k.name)
        lines += wrap(k.meaning, "    ")
    for k in keywords:
        lines.append(f"{k.name} : default {k.default}")
        lines += wrap(k.meaning, "    ")
    if notes:
        for paragraph in notes.strip().split("\n\n"):
            lines += [""] + wrap(" ".join(paragraph.split()), "")
    return "\n".join(lines) + "\n"
