"""Error texts in the user's words: the name and value passed, the allowed values and a
"did you mean" for a near miss. The matching is the core's (``_core.did_you_mean``, in
``src/error.rs``), so a Python-side and a Rust-side message suggest alike."""

from __future__ import annotations

import inspect
from typing import Any, Callable, Iterable, Sequence

from . import _core


def suggestion(word: Any, candidates: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` when ``word`` (a string) is close to a candidate, else ``""``."""
    if not isinstance(word, str):
        return ""
    best = _core.did_you_mean(word, [str(c) for c in candidates])
    return "" if best is None else f"; did you mean {best!r}?"


def choice_error(name: str, value: Any, allowed: Sequence[Any]) -> ValueError:
    """The ``ValueError`` for ``name=value`` outside ``allowed``."""
    names = [a for a in allowed if isinstance(a, str)]
    return ValueError(f"{name}={value!r} is not allowed; choose one of {list(allowed)}{suggestion(value, names)}")


def check_kwargs(where: str, given: Iterable[str], allowed: Sequence[str]) -> None:
    """Raises ``TypeError`` (as Python does) for the first of ``given`` not in ``allowed``,
    naming it, the allowed ones and the one probably meant."""
    for k in given:
        if k not in allowed:
            raise TypeError(
                f"{where}() got an unexpected keyword argument {k!r}{suggestion(k, allowed)} "
                f"(it takes {', '.join(allowed)})"
            )


def keyword_names(f: Callable[..., Any]) -> list[str]:
    """The names ``f`` takes as keywords (not ``self``, ``*args`` or ``**kwargs``)."""
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return [p.name for p in inspect.signature(f).parameters.values() if p.kind in kinds and p.name != "self"]
